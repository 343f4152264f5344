"""Simulating loops: solver defaults for non-Lipschitz laws, and loud failures."""

from __future__ import annotations

import time
import weakref
from collections.abc import Mapping

import control as ct
import numpy as np
from scipy.integrate import solve_ivp

from .engine import NotCompilable, compile_diagram

#: Solver settings used by `simulate` unless overridden (see its docstring).
DEFAULTS = {
    "method": "LSODA",
    "rtol": 1e-6,
    "atol": 1e-6,
    "max_step": np.inf,
    "max_nfev": 200_000,
    "max_state": 1e8,
    "n_points": 2001,
}


ENGINES = ("auto", "compiled", "python-control")
_COMPILED: weakref.WeakKeyDictionary = weakref.WeakKeyDictionary()


def _engine(loop, engine: str):
    """``(rhs, out, name)`` of a loop: compiled once and cached, or python-control's own."""
    if engine not in ENGINES:
        raise ValueError(f"engine must be one of {ENGINES}, got {engine!r}")
    if engine != "python-control":
        try:
            compiled = _COMPILED.get(loop)
            if compiled is None:
                compiled = _COMPILED[loop] = compile_diagram(loop)
            return compiled.rhs, compiled.out, "compiled"
        except NotCompilable:
            if engine == "compiled":
                raise
    return loop._rhs, loop._out, "python-control"


class SimulationError(RuntimeError):
    """A simulation failed, diverged or exceeded its budget.

    ``.t`` is the time it stopped at and ``.nfev`` the number of
    right-hand-side evaluations spent.
    """

    def __init__(self, message: str, t: float, nfev: int):
        super().__init__(message)
        self.t = t
        self.nfev = nfev


class _Guard:
    """Wraps a right-hand side: counts calls, stops on non-finite or huge states."""

    def __init__(self, rhs, labels, max_nfev, max_state):
        self.rhs, self.labels = rhs, labels
        self.max_nfev, self.max_state = max_nfev, max_state
        self.nfev = 0
        self.t = 0.0

    def __call__(self, t, x):
        self.nfev += 1
        self.t = t
        if self.nfev > self.max_nfev:
            raise SimulationError(
                f"stopped at t = {t:.6g} s after {self.max_nfev} right-hand-side "
                "evaluations (max_nfev); the solver is crawling, typically near a "
                "non-Lipschitz point: loosen atol, set max_step, use a fixed-step "
                "method, or raise max_nfev",
                t,
                self.nfev,
            )
        dx = self.rhs(t, x)
        if not (np.all(np.isfinite(dx)) and np.all(np.abs(x) <= self.max_state)):
            bad = [
                lbl
                for lbl, xi, di in zip(self.labels, x, dx)
                if not (np.isfinite(di) and abs(xi) <= self.max_state)
            ]
            raise SimulationError(
                f"simulation diverged at t = {t:.6g} s: state(s) {bad} are not finite "
                f"or exceed max_state = {self.max_state:g}",
                t,
                self.nfev,
            )
        return dx


def simulate(
    loop: ct.NonlinearIOSystem,
    T,
    x0,
    params: Mapping[str, float] | None = None,
    *,
    method: str = DEFAULTS["method"],
    rtol: float = DEFAULTS["rtol"],
    atol: float = DEFAULTS["atol"],
    max_step: float = DEFAULTS["max_step"],
    t_eval=None,
    max_nfev: int = DEFAULTS["max_nfev"],
    max_state: float = DEFAULTS["max_state"],
    engine: str = "auto",
) -> ct.TimeResponseData:
    """Simulate a closed loop (no external inputs) from ``x0``.

    Parameters
    ----------
    loop : control.NonlinearIOSystem
        A loop from `closed_loop`, or any continuous-time python-control
        system without inputs.
    T : float or array_like
        Horizon in seconds (outputs on ``n_points`` evenly spaced times) or
        the times at which to report the response.
    x0 : array_like
        Full initial state, e.g. from `initial_state`.
    params : mapping, optional
        Parameter values for this run (``{"K2": 40, "tau3": 0.005}``); the
        blocks' defaults otherwise.
    method, rtol, atol, max_step
        Passed to `scipy.integrate.solve_ivp`. Defaults: ``LSODA`` with
        ``rtol = atol = 1e-6``. The laws are not Lipschitz at s_i = 0 and the
        filters make the loop mildly stiff (1/τ of several hundred): LSODA
        switches to a stiff method where needed, and an absolute tolerance
        far below the size of the boundary-layer errors only buys
        evaluations near the origin (see the README's measurements).
    t_eval : array_like, optional
        Report times (overrides ``T``'s grid).
    max_nfev : int, optional
        Budget of right-hand-side evaluations; past it a `SimulationError`
        says at which time the solver was crawling.
    max_state : float, optional
        A state larger than this in magnitude counts as divergence.
    engine : {"auto", "compiled", "python-control"}
        How the loop's right-hand side is evaluated. ``"compiled"``
        flattens the diagram once into one evaluation pass (see
        `ftdsc_blocks.engine`); ``"python-control"`` uses the loop's own
        ``_rhs``/``_out``, as `control.input_output_response` does;
        ``"auto"`` (default) compiles and falls back to python-control for
        a diagram it cannot compile. Both give the same trajectories.

    Returns
    -------
    control.TimeResponseData
        Outputs, states and parameters labelled as in the loop, with
        ``.nfev`` (right-hand-side evaluations), ``.wall_time`` (s) and
        ``.engine`` added.

    Raises
    ------
    SimulationError
        If the solver fails, the state diverges or becomes non-finite, or
        the evaluation budget runs out; the message gives the time.

    Examples
    --------
    >>> import ftdsc_blocks as fb
    >>> model = fb.StrictFeedbackModel(order=2)
    >>> loop = fb.closed_loop(
    ...     fb.plant(model),
    ...     fb.ftdsc_controller(model, K=[1, 10], gamma=[1, 50], alpha=0.8, tau=0.01),
    ...     fb.constant_reference(0.0))
    >>> resp = fb.simulate(loop, 15.0, fb.initial_state(loop, plant=[5.0, 0.0]))
    >>> bool(abs(resp.outputs[0, -1]) < 1e-3)      # x1 regulated to the origin
    True
    """
    if not isinstance(loop, ct.NonlinearIOSystem):
        raise TypeError(
            f"loop must be a python-control NonlinearIOSystem, got {type(loop).__name__}"
        )
    if loop.ninputs:
        raise ValueError(
            f"simulate takes a loop without inputs; this one has {loop.input_labels}. "
            "Use control.input_output_response for driven systems."
        )
    if t_eval is None:
        if np.ndim(T) == 0:
            if not float(T) > 0:
                raise ValueError(f"T (horizon) must be positive, got {T}")
            t_eval = np.linspace(0.0, float(T), DEFAULTS["n_points"])
        else:
            t_eval = np.asarray(T, dtype=float)
    t_eval = np.asarray(t_eval, dtype=float)
    if t_eval.ndim != 1 or t_eval.size < 2 or np.any(np.diff(t_eval) <= 0):
        raise ValueError("T or t_eval must be increasing times (at least two)")
    x0 = np.asarray(x0, dtype=float).reshape(-1)
    if x0.size != loop.nstates:
        raise ValueError(
            f"x0 must have {loop.nstates} entries ({loop.state_labels}), got {x0.size}"
        )
    if max_nfev < 1:
        raise ValueError(f"max_nfev must be a positive integer, got {max_nfev}")

    params = dict(params or {})
    unknown = sorted(set(params) - set(loop.params))
    if unknown:
        raise ValueError(
            f"params {unknown} are not parameters of this loop; it has {sorted(loop.params)}"
        )
    loop_rhs, loop_out, engine_used = _engine(loop, engine)
    loop._update_params(params)
    no_input = np.zeros(0)

    def rhs(t, x):
        return loop_rhs(t, x, no_input)

    guard = _Guard(rhs, loop.state_labels, max_nfev, max_state)
    start = time.perf_counter()
    guard(t_eval[0], x0)  # fail at t0 already if the blocks give no finite value
    soln = solve_ivp(
        guard,
        (t_eval[0], t_eval[-1]),
        x0,
        method=method,
        t_eval=t_eval,
        rtol=rtol,
        atol=atol,
        max_step=max_step,
    )
    if not soln.success:
        raise SimulationError(
            f"solver {method} failed at t = {guard.t:.6g} s: {soln.message}",
            guard.t,
            guard.nfev,
        )
    y = np.column_stack([loop_out(t, x, no_input) for t, x in zip(soln.t, soln.y.T)])
    wall = time.perf_counter() - start
    if not np.all(np.isfinite(y)):
        k = int(np.argmax(~np.all(np.isfinite(y), axis=0)))
        raise SimulationError(
            f"outputs are not finite at t = {soln.t[k]:.6g} s", soln.t[k], guard.nfev
        )
    resp = ct.TimeResponseData(
        soln.t,
        y,
        soln.y,
        np.zeros((0, soln.t.size)),
        output_labels=loop.output_labels,
        state_labels=loop.state_labels,
        input_labels=[],
        sysname=loop.name,
        title=f"Response of {loop.name}",
        params=loop.params | params,
        success=True,
        issiso=False,
        return_x=True,
    )
    resp.nfev = guard.nfev
    resp.wall_time = wall
    resp.engine = engine_used
    return resp
