"""Speed of block diagrams, side by side in one process and one run.

    python benchmarks/speed.py [--repeat 3]

For each case, the same equations with the same method, tolerances and
report times, three ways:

- ``stock``: `control.input_output_response` on the loop of blocks;
- ``fb``: `ftdsc_blocks.simulate` on the same loop (compiled diagram,
  outputs included);
- ``flat``: `scipy.integrate.solve_ivp` on a hand-written flat right-hand
  side of the same equations (tests/flat_models.py), states only; and
  ``flat with signals``, the same plus the controller's signals (virtual
  controls, filter derivatives, u) at every report time, which is what
  ``fb`` returns besides the states.

Times are the best of ``--repeat`` runs (stock: one run). "fb integration"
is the integration alone (``resp.solve_time``), comparable to ``flat``; "fb"
includes evaluating every output at every report time, comparable to
``flat with signals``. The accuracy columns are the largest state
difference of ``fb`` against ``stock`` and against ``flat``, relative to
that state's range.
"""

import argparse
import sys
import tempfile
import time
from pathlib import Path

import control as ct
import numpy as np
from scipy.integrate import solve_ivp

sys.path.insert(0, str(Path(__file__).parents[1] / "tests"))

import flat_models  # noqa: E402

import ftdsc_blocks as fb  # noqa: E402
from ftdsc_blocks import paper  # noqa: E402
from ftdsc_blocks.reproduce import reproduce  # noqa: E402


def cases():
    """(name, loop, x0, times, solver options, flat rhs, flat signals(t, z))."""
    lsoda = {"method": "LSODA", "rtol": 1e-6, "atol": 1e-6}
    for ctrl, (rhs, signals, _) in [
        ("ftdsc", flat_models.ex41_flat(0.01)),
        ("dsc", (*flat_models.dsc_flat((40, 40, 60), 0.01), None)),
    ]:
        ex = paper.example_41(ctrl, 0.01)
        yield f"Ex 4.1 {ctrl.upper()} tau=0.01", ex.loop, ex.x0, ex.timepts, lsoda, rhs, signals
    ex = paper.example_42("fts")
    rk45 = {"method": "RK45", "rtol": 1e-6, "atol": 1e-4}
    yield ("Ex 4.2 FTS", ex.loop, ex.x0, ex.timepts, rk45, *flat_models.ex42_fts_flat())
    ex = paper.example_42("ftdsc")
    yield ("Ex 4.2 FTDSC", ex.loop, ex.x0, ex.timepts, lsoda, *flat_models.ex42_ftdsc_flat())
    loop = flat_models.mixed_loop(paper.example_41_model())
    x0 = fb.initial_state(loop, plant=[0.2, 0.2, 0.2], states={"dist_x[0]": 1.0})
    ex = paper.example_41("ftdsc")
    yield (
        "mixed: FTDSC + user nlsys + ss + summing junction",
        loop,
        x0,
        ex.timepts,
        lsoda,
        flat_models.mixed_flat,
        lambda t, z: flat_models.ex41_flat(0.01)[1](t, z[:5]),
    )
    loop, rhs, _, signals = flat_models.fourth_order()
    x0 = fb.initial_state(loop, plant=[1.0, -0.5, 0.3, 0.0])
    yield "4th order, nominal terms", loop, x0, np.linspace(0, 3, 1501), lsoda, rhs, signals


def best(fun, repeat):
    """Shortest wall time of ``repeat`` calls, and the last result."""
    times, result = [], None
    for _ in range(repeat):
        start = time.perf_counter()
        result = fun()
        times.append(time.perf_counter() - start)
    return min(times), result


def _relative(a, b):
    """Largest difference, relative to each state's range."""
    return (np.abs(a - b).max(axis=1) / np.abs(b).max(axis=1).clip(1e-300)).max()


def run_case(loop, x0, t, opts, rhs, signals, repeat):
    tol = {k: opts[k] for k in ("rtol", "atol")}

    def stock():
        return ct.input_output_response(
            loop, t, 0, x0, solve_ivp_method=opts["method"], solve_ivp_kwargs=tol
        )

    def ours():
        return fb.simulate(loop, t, x0, max_nfev=10**7, **opts)

    def flat():
        return solve_ivp(rhs, (t[0], t[-1]), x0, t_eval=t, **opts)

    def flat_with_signals():
        soln = flat()
        soln.signals = [signals(ti, zi) for ti, zi in zip(soln.t, soln.y.T)]
        return soln

    t_stock, r_stock = best(stock, 1)
    t_fb, r_fb = best(ours, repeat)
    r_fb.solve_time = min(ours().solve_time for _ in range(repeat))
    t_flat, r_flat = best(flat, repeat)
    t_flat_sig, _ = best(flat_with_signals, repeat)
    return {
        "nfev": f"{r_fb.nfev} / {r_flat.nfev}",
        "stock": t_stock,
        "fb": t_fb,
        "fb_solve": r_fb.solve_time,
        "flat": t_flat,
        "flat_signals": t_flat_sig,
        "d_stock": _relative(r_fb.states, r_stock.states),
        "d_flat": _relative(r_fb.states, r_flat.y),
    }


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeat", type=int, default=5)
    args = parser.parse_args(argv)
    print(
        "| case | RHS evaluations (fb / flat) | stock (s) | fb (s) | flat (s) | stock / flat "
        "| fb integration / flat | fb / flat with signals | state difference fb - stock "
        "| state difference fb - flat |"
    )
    print("|---|---|---|---|---|---|---|---|---|---|")
    for name, loop, x0, t, opts, rhs, signals in cases():
        r = run_case(loop, x0, t, opts, rhs, signals, args.repeat)
        print(
            f"| {name} | {r['nfev']} | {r['stock']:.3f} | {r['fb']:.3f} | {r['flat']:.3f} "
            f"| {r['stock'] / r['flat']:.0f} | {r['fb_solve'] / r['flat']:.2f} "
            f"| {r['fb'] / r['flat_signals']:.2f} | {r['d_stock']:.1e} | {r['d_flat']:.1e} |",
            flush=True,
        )
    with tempfile.TemporaryDirectory() as out:
        start = time.perf_counter()
        reproduce(Path(out))
        print(
            f"\nfull reproduction (python -m ftdsc_blocks reproduce): "
            f"{time.perf_counter() - start:.1f} s"
        )


if __name__ == "__main__":
    main()
