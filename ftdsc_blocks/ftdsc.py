"""The FTDSC controller: n surface laws and n-1 filters in one diagram (Section 3.1)."""

from __future__ import annotations

from collections.abc import Sequence

import control as ct

from ._checks import _nonnegative, _open_unit, _per_step, _positive
from .filters import first_order_filter
from .laws import ftdsc_law
from .model import StrictFeedbackModel


def _dsc_interconnect(
    model: StrictFeedbackModel, laws: list, taus: list[float], name: str
) -> ct.InterconnectedSystem:
    """Wire surface laws 1..n and filters 2..n into one controller block.

    From outside: inputs ``x1..xn, x1d, x1d_dot``, first output ``u``. The
    internal signals ``s_i``, ``x̄_i``, ``x_id``, ``x_id'`` and the
    boundary-layer errors ``y_i = x_id - x̄_i`` (eq. 30) are outputs too.
    """
    n = model.order
    filters = [first_order_filter(i, tau) for i, tau in zip(range(2, n + 1), taus)]
    steps = range(2, n + 1)
    outlist = (
        ["u"]
        + [f"s{i}" for i in range(1, n + 1)]
        + [f"x{i}bar" for i in steps]
        + [f"x{i}d" for i in steps]
        + [f"x{i}d_dot" for i in steps]
        + [[f"filter{i}.x{i}d", f"-law{i - 1}.x{i}bar"] for i in steps]
    )
    outputs = outlist[: 1 + n + 3 * (n - 1)] + [f"y{i}" for i in steps]
    return ct.interconnect(
        laws + filters,
        inplist=[f"x{i}" for i in range(1, n + 1)] + ["x1d", "x1d_dot"],
        inputs=[f"x{i}" for i in range(1, n + 1)] + ["x1d", "x1d_dot"],
        outlist=outlist,
        outputs=outputs,
        name=name,
    )


def _check_model(model) -> int:
    if not isinstance(model, StrictFeedbackModel):
        raise TypeError(f"model must be a StrictFeedbackModel, got {type(model).__name__}")
    return model.order


def ftdsc_controller(
    model: StrictFeedbackModel,
    K: Sequence[float] | float,
    gamma: Sequence[float | None] | float | None = None,
    alpha: float = 0.7,
    tau: Sequence[float] | float = 0.01,
    epsilon: float | None = None,
    *,
    name: str = "ftdsc",
) -> ct.InterconnectedSystem:
    """Finite-time dynamic surface controller (eq. 12-29) as one block.

    Parameters
    ----------
    model : StrictFeedbackModel
        Nominal terms f_i^0 (cancelled) and bounds ρ_i (for γ_i).
    K : sequence of n floats, or float
        Gains K_1..K_n > 0 (parameters ``K1``..``Kn``).
    gamma : sequence of n floats or None, float, or None
        Constant gains γ_i >= 0 (parameters ``gamma{i}``). An entry None,
        or ``gamma=None`` for all, computes γ_i = ρ_i²/(2ε) + 3/2 from the
        model's bounds at every instant (SPEC decision: γ_n gets the same
        formula); that needs ``epsilon`` and a model with bounds.
    alpha : float
        Exponent α in (0, 1), shared by every step (parameter ``alpha``).
    tau : sequence of n-1 floats, or float
        Filter time constants τ_2..τ_n > 0 (parameters ``tau2``..``taun``).
    epsilon : float, optional
        ε > 0 (parameter ``epsilon``).
    name : str, optional
        Block name (default ``"ftdsc"``).

    Returns
    -------
    control.InterconnectedSystem
        Inputs ``x1..xn, x1d, x1d_dot``; outputs ``u``, ``s1..sn``,
        ``x2bar..xnbar``, ``x2d..xnd``, ``x2d_dot..xnd_dot``, ``y2..yn``;
        states ``filter{i}_x{i}d``. Inside: blocks ``law1..lawn`` and
        ``filter2..filtern``.

    Examples
    --------
    The controller of Example 4.1:

    >>> import ftdsc_blocks as fb
    >>> model = fb.StrictFeedbackModel(order=3)
    >>> ctrl = fb.ftdsc_controller(model, K=[20, 30, 30], gamma=[5, 5, 5],
    ...                            alpha=0.7, tau=[0.01, 0.01])
    >>> ctrl.input_labels
    ['x1', 'x2', 'x3', 'x1d', 'x1d_dot']
    >>> sorted(ctrl.params)
    ['K1', 'K2', 'K3', 'alpha', 'gamma1', 'gamma2', 'gamma3', 'tau2', 'tau3']
    """
    n = _check_model(model)
    Ks = _per_step("K", K, n, 1, _positive)
    taus = _per_step("tau", tau, n - 1, 2, _positive)
    alpha = _open_unit("alpha", alpha)
    if epsilon is not None:
        epsilon = _positive("epsilon", epsilon)
    gammas = _per_step(
        "gamma", gamma, n, 1, lambda label, g: None if g is None else _nonnegative(label, g)
    )
    if any(g is None for g in gammas):
        if all(b is None for b in model.bounds):
            raise ValueError(
                "gamma was not given (or has None entries) and the model has no "
                "bounds rho_i to compute it from; give gamma or the model's bounds"
            )
        if epsilon is None:
            raise ValueError("gamma computed from the bounds needs epsilon > 0")
    laws = [
        ftdsc_law(model, i, K=k, gamma=g, alpha=alpha, epsilon=epsilon)
        for i, (k, g) in enumerate(zip(Ks, gammas), start=1)
    ]
    return _dsc_interconnect(model, laws, taus, name)
