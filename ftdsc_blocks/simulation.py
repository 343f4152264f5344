"""Simulating loops: solver defaults for non-Lipschitz laws, and loud failures."""

from __future__ import annotations

import math
import time
import weakref
from collections.abc import Mapping

import control as ct
import numpy as np
from scipy.integrate import solve_ivp
from scipy.optimize import OptimizeResult

from .engine import NotCompilable, compile_diagram

_METHOD, _RTOL, _ATOL, _MAX_STEP = "LSODA", 1e-6, 1e-6, float("inf")
_MAX_NFEV, _MAX_STATE, _N_POINTS = 200_000, 1e8, 2001

#: Solver settings used by `simulate` unless overridden (see its docstring).
DEFAULTS = {
    "method": _METHOD,
    "rtol": _RTOL,
    "atol": _ATOL,
    "max_step": _MAX_STEP,
    "max_nfev": _MAX_NFEV,
    "max_state": _MAX_STATE,
    "n_points": _N_POINTS,
}


ENGINES = ("auto", "compiled", "python-control")
_COMPILED: weakref.WeakKeyDictionary = weakref.WeakKeyDictionary()


def _engine(loop, engine: str):
    """A loop's compiled diagram (cached) or None for python-control's own evaluation."""
    if engine not in ENGINES:
        raise ValueError(f"engine must be one of {ENGINES}, got {engine!r}")
    if engine == "python-control":
        return None
    if loop not in _COMPILED:
        try:
            _COMPILED[loop] = compile_diagram(loop)
        except NotCompilable as err:
            _COMPILED[loop] = err  # remembered, so it is not tried again
    compiled = _COMPILED[loop]
    if isinstance(compiled, NotCompilable):
        if engine == "compiled":
            raise compiled
        return None
    return compiled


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
    """Wraps a right-hand side: counts calls, stops on non-finite or huge states.

    ``guard.fun`` is what the solver calls; its check is one dot product, so
    that it costs little next to the right-hand side.
    """

    def __init__(self, rhs, labels, max_nfev, max_state):
        self.labels, self.max_nfev, self.max_state = labels, max_nfev, max_state
        self.nfev, self.t = 0, 0.0
        limit = max_state * max_state
        no_input = np.zeros(0)

        def fun(t, x):
            self.nfev += 1
            self.t = t
            if self.nfev > max_nfev:
                self._budget(t)
            # A non-finite derivative shows in the next state the solver tries.
            if not x @ x <= limit:
                self._diverged(t, x)
            return rhs(t, x, no_input)

        self.fun = fun

    def _budget(self, t):
        self.t = t
        raise SimulationError(
            f"stopped at t = {t:.6g} s after {self.max_nfev} right-hand-side "
            "evaluations (max_nfev); the solver is crawling, typically near a "
            "non-Lipschitz point: loosen atol, set max_step, use the fixed-step "
            "method 'RK4', or raise max_nfev",
            t,
            self.nfev,
        )

    def _diverged(self, t, x):
        self.t = t
        bad = [lbl for lbl, xi in zip(self.labels, x) if not abs(xi) <= self.max_state]
        raise SimulationError(
            f"simulation diverged at t = {t:.6g} s: state(s) {bad} are not finite "
            f"or exceed max_state = {self.max_state:g}",
            t,
            self.nfev,
        )


def _rk4(fun, t_eval, x0, step):
    """Classical fixed-step Runge-Kutta through every report time.

    Each report interval is cut into equal steps no longer than ``step``, so
    the cost is known in advance: 4 evaluations per step.
    """
    y = np.empty((x0.size, t_eval.size))
    y[:, 0] = x = x0
    for k in range(1, t_eval.size):
        t, span = t_eval[k - 1], t_eval[k] - t_eval[k - 1]
        m = max(1, math.ceil(span / step - 1e-9))
        h = span / m
        for _ in range(m):
            k1 = fun(t, x)
            k2 = fun(t + h / 2, x + h / 2 * k1)
            k3 = fun(t + h / 2, x + h / 2 * k2)
            k4 = fun(t + h, x + h * k3)
            x = x + h / 6 * (k1 + 2 * k2 + 2 * k3 + k4)
            t += h
        y[:, k] = x
    return OptimizeResult(t=t_eval, y=y, success=True, message="")


def simulate(
    loop: ct.NonlinearIOSystem,
    T,
    x0,
    params: Mapping[str, float] | None = None,
    *,
    method: str = _METHOD,
    rtol: float = _RTOL,
    atol: float = _ATOL,
    max_step: float = _MAX_STEP,
    t_eval=None,
    max_nfev: int = _MAX_NFEV,
    max_state: float = _MAX_STATE,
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
        Passed to `scipy.integrate.solve_ivp`; ``method="RK4"`` is instead
        the classical fixed-step Runge-Kutta method with step ``max_step``
        (cost known in advance, 4 evaluations a step; ``rtol``/``atol``
        unused), for loops whose adaptive cost runs away near a
        non-Lipschitz point. Defaults: ``LSODA`` with
        ``rtol = atol = 1e-6``. The laws are not Lipschitz at s_i = 0 and the
        filters make the loop mildly stiff (1/τ = 100 to 200 in the paper): LSODA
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
        ``.nfev`` (right-hand-side evaluations), ``.wall_time`` (s, of
        which ``.solve_time`` integrating, the rest evaluating outputs) and
        ``.engine`` added.

    Raises
    ------
    SimulationError
        If the solver fails, the state diverges or becomes non-finite, or
        the evaluation budget runs out; the message gives the time.

    Examples
    --------
    >>> import ftdsc_blocks as fb
    >>> loop = fb.paper.example_42("ftdsc").loop      # FTDSC on the double integrator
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
            t_eval = np.linspace(0.0, float(T), _N_POINTS)
        else:
            t_eval = T
    t_eval = np.asarray(t_eval, dtype=float)
    if t_eval.ndim != 1 or t_eval.size < 2 or np.any(np.diff(t_eval) <= 0):
        raise ValueError("T or t_eval must be increasing times (at least two)")
    x0 = np.asarray(x0, dtype=float).reshape(-1)
    if x0.size != loop.nstates:
        raise ValueError(
            f"x0 must have {loop.nstates} entries ({loop.state_labels}), got {x0.size}"
        )
    if method == "RK4" and not (0 < max_step < np.inf):
        raise ValueError("method 'RK4' is fixed-step: give max_step, the step size (s)")
    if max_nfev < 1:
        raise ValueError(f"max_nfev must be a positive integer, got {max_nfev}")

    params = dict(params or {})
    unknown = sorted(set(params) - set(loop.params))
    if unknown:
        raise ValueError(
            f"params {unknown} are not parameters of this loop; it has {sorted(loop.params)}"
        )
    compiled = _engine(loop, engine)
    loop._update_params(params)
    if compiled is not None:
        (loop_rhs, loop_out), engine_used = compiled.bind(), "compiled"
    else:
        loop_rhs, loop_out, engine_used = loop._rhs, loop._out, "python-control"
    no_input = np.zeros(0)

    guard = _Guard(loop_rhs, loop.state_labels, max_nfev, max_state)
    start = time.perf_counter()
    if not np.all(np.isfinite(guard.fun(t_eval[0], x0))):  # fail at t0 if the blocks do
        raise SimulationError(
            f"right-hand side is not finite at t = {t_eval[0]:.6g} s, the initial state",
            t_eval[0],
            guard.nfev,
        )
    if method == "RK4":
        soln = _rk4(guard.fun, t_eval, x0, max_step)
    else:
        soln = solve_ivp(
            guard.fun,
            (t_eval[0], t_eval[-1]),
            x0,
            method=method,
            t_eval=t_eval,
            rtol=rtol,
            atol=atol,
            max_step=max_step,
        )
    solve_time = time.perf_counter() - start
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
    resp.solve_time = solve_time
    resp.engine = engine_used
    return resp
