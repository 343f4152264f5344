"""What every dynamic surface controller shares: surface-law blocks and their wiring.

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

from ._values import _floats, _takes_lists
from .filters import first_order_filter
from .model import StrictFeedbackModel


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


def _law_block(model, i, feedback, params, name, reads_states=False) -> ct.NonlinearIOSystem:
    """Assemble the block of step i around ``feedback(s, x, params)``.

    ``x`` (the states x1..xi) is passed to ``feedback`` only when
    ``reads_states`` says it uses them; otherwise it is None.
    """
    n = model.order
    inputs, outputs = law_signal_names(n, i)
    nominal = model.nominal[i - 1]
    reads_states = reads_states or nominal is not None

    def outfcn(t, x, u, params):
        v = _floats(u)
        s = v[i - 1] - v[i]
        xs = np.array(v[:i]) if reads_states else None  # the model's terms take arrays
        out = v[i + 1] - feedback(s, xs, params)
        if nominal is not None:
            out -= nominal(xs)
        return [out, s]

    return _takes_lists(
        ct.nlsys(None, outfcn, inputs=inputs, outputs=outputs, params=params, name=name)
    )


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
