"""The surface laws of dynamic surface control, one block per step.

Step i (eq. 12-14, 20-22, 24-28) computes the surface ``s_i`` and either the
virtual control x̄_{i+1} (i < n) or the control u (i = n):

    s_1 = x1 - x1d,       s_i = x_i - x_id
    out = -f_i^0(x1..xi) - feedback_i(s_i) + (x1d' or x_id')

FTDSC feeds back ``K_i sig(s_i, α) + γ_i s_i``; DSC feeds back ``K_i s_i``.
The derivative term is read from the reference (i = 1) or from filter i.
"""

from __future__ import annotations

import control as ct
import numpy as np

from ._checks import _nonnegative, _open_unit, _positive
from .model import StrictFeedbackModel
from .powers import _sig_scalar


def law_signal_names(n: int, i: int) -> tuple[list[str], list[str]]:
    """Inputs and outputs of the surface law of step i in an order-n design.

    >>> law_signal_names(3, 1)
    (['x1', 'x1d', 'x1d_dot'], ['x2bar', 's1'])
    >>> law_signal_names(3, 3)
    (['x1', 'x2', 'x3', 'x3d', 'x3d_dot'], ['u', 's3'])
    """
    states = [f"x{k}" for k in range(1, i + 1)]
    target = "x1d" if i == 1 else f"x{i}d"
    inputs = states + [target, f"{target}_dot"]
    outputs = ["u" if i == n else f"x{i + 1}bar", f"s{i}"]
    return inputs, outputs


def _check_step(model, i) -> int:
    if not isinstance(model, StrictFeedbackModel):
        raise TypeError(f"model must be a StrictFeedbackModel, got {type(model).__name__}")
    n = model.order
    if isinstance(i, bool) or not isinstance(i, int) or not 1 <= i <= n:
        raise ValueError(f"step i must be an integer in 1..{n} for this model, got {i!r}")
    return n


def _law_block(model, i, feedback, params, name) -> ct.NonlinearIOSystem:
    """Assemble the block of step i around ``feedback(s, x, params)``."""
    n = model.order
    inputs, outputs = law_signal_names(n, i)
    nominal = model.nominal[i - 1]

    def outfcn(t, x, u, params):
        xs = u[:i]
        s = u[i - 1] - u[i]
        out = u[i + 1] - feedback(s, xs, params)
        if nominal is not None:
            out -= nominal(xs)
        return np.array([out, s])

    return ct.nlsys(
        None, outfcn, inputs=inputs, outputs=outputs, params=params, name=name
    )


def ftdsc_law(
    model: StrictFeedbackModel,
    i: int,
    K: float,
    gamma: float | None = None,
    alpha: float = 0.7,
    epsilon: float | None = None,
    *,
    name: str | None = None,
) -> ct.NonlinearIOSystem:
    """The FTDSC surface law of step i (eq. 14, 18, 22, 28) as a block.

    ::

        out = -f_i^0 - K_i sig(s_i, α) - γ_i s_i + (x1d' or x_id')

    Parameters
    ----------
    model : StrictFeedbackModel
        Supplies f_i^0 and, when ``gamma`` is None, the bound ρ_i.
    i : int
        Step, 1..n.
    K : float
        Gain K_i > 0 (parameter ``K{i}``).
    gamma : float, optional
        Constant γ_i >= 0 (parameter ``gamma{i}``). If None, γ_i is computed
        at every instant from the bound: ``γ_i = ρ_i(x1..xi)²/(2ε) + 3/2``
        (after eq. 14); ρ_i = None counts as 0.
    alpha : float
        Exponent α in (0, 1) (parameter ``alpha``).
    epsilon : float, optional
        ε > 0 (parameter ``epsilon``), required when ``gamma`` is None.
    name : str, optional
        Block name, default ``"law{i}"``.

    Returns
    -------
    control.NonlinearIOSystem
        Static block; signals as in `law_signal_names`.

    Examples
    --------
    >>> import ftdsc_blocks as fb
    >>> law = fb.ftdsc_law(fb.StrictFeedbackModel(order=2), 1, K=1.0, gamma=2.0,
    ...                    alpha=0.5)
    >>> law.output(0.0, [], [4.0, 0.0, 0.0]).tolist()   # x1 = 4, x1d = x1d' = 0
    [-10.0, 4.0]
    """
    _check_step(model, i)
    params = {f"K{i}": _positive(f"K{i}", K), "alpha": _open_unit("alpha", alpha)}
    k_key, g_key = f"K{i}", f"gamma{i}"
    if gamma is not None:
        params[g_key] = _nonnegative(g_key, gamma)
        if epsilon is not None:
            params["epsilon"] = _positive("epsilon", epsilon)

        def feedback(s, xs, p):
            return p[k_key] * _sig_scalar(s, p["alpha"]) + p[g_key] * s

    else:
        if epsilon is None:
            raise ValueError(
                f"gamma{i} is None, so it is computed from the bound rho{i} with "
                "epsilon; give epsilon > 0 (or a constant gamma)"
            )
        params["epsilon"] = _positive("epsilon", epsilon)
        rho = model.bounds[i - 1]

        def feedback(s, xs, p):
            r = 0.0 if rho is None else rho(xs)
            gamma = gamma_from_bound(r, p["epsilon"])
            return p[k_key] * _sig_scalar(s, p["alpha"]) + gamma * s

    return _law_block(model, i, feedback, params, name or f"law{i}")


def gamma_from_bound(rho: float, epsilon: float) -> float:
    """``γ = ρ² / (2ε) + 3/2``, the gain formula after eq. (14).

    >>> gamma_from_bound(2.0, 0.5)
    5.5
    """
    return rho * rho / (2.0 * epsilon) + 1.5
