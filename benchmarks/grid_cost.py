"""Cost of the non-Lipschitz loops over a grid of initial states.

    python benchmarks/grid_cost.py [--points 11]

Example 4.2 (FTS and FTDSC) from every x(0) of a grid on [-5, 5]^2, and
Example 4.1 (FTDSC, tau = 0.01) from a grid of x(0) on [-1, 1]^3, each
under several solver settings. Per setting: runs, runs stopped by the
evaluation budget (max_nfev = 200,000) with the time they reached, and the
worst and median right-hand-side evaluations and wall time of the runs
that finished, with the worst final |x| (Example 4.2) or max |e| after 1 s
(Example 4.1).
"""

import argparse
import itertools
import time

import numpy as np

import ftdsc_blocks as fb
from ftdsc_blocks import paper

SETTINGS_42 = {
    "defaults (LSODA, atol 1e-6)": {"method": "LSODA", "rtol": 1e-6, "atol": 1e-6},
    "RK45, atol 1e-4 (paper.example_42 for FTS)": {"method": "RK45", "atol": 1e-4},
    "RK4, fixed step 1e-3": {"method": "RK4", "max_step": 1e-3},
}
SETTINGS_41 = {"defaults (LSODA, atol 1e-6)": {"method": "LSODA", "rtol": 1e-6, "atol": 1e-6}}


def sweep(make, grid, settings, measure):
    for label, opts in settings.items():
        nfev, wall, worst, stopped = [], [], 0.0, []
        for x0 in grid:
            ex = make(x0)
            start = time.perf_counter()
            try:
                resp = ex.simulate(**opts)
            except fb.SimulationError as err:
                stopped.append((x0, err.t, time.perf_counter() - start))
                continue
            nfev.append(resp.nfev)
            wall.append(resp.wall_time)
            worst = max(worst, measure(resp))
        note = ""
        if stopped:
            x0, t, w = max(stopped, key=lambda s: s[2])
            x0 = tuple(round(float(v), 2) for v in x0)
            note = f"{len(stopped)} stopped (slowest: x0={x0}, t={t:.3g} s, after {w:.1f} s)"
        done = f"{max(nfev)} / {int(np.median(nfev))}" if nfev else "-"
        times = f"{max(wall):.2f} / {np.median(wall):.2f}" if wall else "-"
        yield label, len(grid), done, times, f"{worst:.2g}" if nfev else "-", note


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--points", type=int, default=11, help="grid points per axis")
    args = parser.parse_args(argv)
    axis = np.linspace(-5, 5, args.points)
    grid42 = [(a, b) for a, b in itertools.product(axis, axis)]
    axis41 = np.linspace(-1, 1, 3)
    grid41 = list(itertools.product(axis41, axis41, axis41))

    def final_norm(resp):
        return float(np.hypot(fb.signal(resp, "x1")[-1], fb.signal(resp, "x2")[-1]))

    def steady_error(resp):
        return fb.tracking_metrics(resp)["max_error"]

    print(
        "| loop | setting | runs | RHS evaluations, worst / median | wall time (s), "
        "worst / median | worst final abs(x) or max abs(e) | stopped by budget |"
    )
    print("|---|---|---|---|---|---|---|")
    for ctrl in ("fts", "ftdsc"):
        rows = sweep(lambda x0, c=ctrl: paper.example_42(c, x0=x0), grid42, SETTINGS_42, final_norm)
        for row in rows:
            print(f"| Ex 4.2 {ctrl.upper()} | " + " | ".join(map(str, row)) + " |", flush=True)

    def ex41(x0):
        ex = paper.example_41("ftdsc", 0.01)
        ex.x0 = fb.initial_state(ex.loop, plant=list(x0))
        return ex

    for row in sweep(ex41, grid41, SETTINGS_41, steady_error):
        print("| Ex 4.1 FTDSC tau=0.01 | " + " | ".join(map(str, row)) + " |", flush=True)


if __name__ == "__main__":
    main()
