"""The first-order filters of dynamic surface control, eq. (15), (19), (23), (27), (29)."""

from __future__ import annotations

import control as ct

from ._checks import _positive
from ._values import _floats, _takes_lists


class FirstOrderFilter(ct.NonlinearIOSystem):
    """A filter block ``τ_i x_id' + x_id = x̄_i``, built by `first_order_filter`.

    A `control.NonlinearIOSystem`; ``.index`` is the paper's i. Tools such
    as `initial_state` recognise filters by this class, wherever they sit in
    a diagram.
    """

    index: int


def first_order_filter(i: int, tau: float, *, name: str | None = None) -> FirstOrderFilter:
    """Filter i of a dynamic surface controller.

    ::

        τ_i x_id' + x_id = x̄_i,      x_id' = (x̄_i - x_id) / τ_i   (eq. 29)

    The derivative output is what the next surface law uses in place of an
    analytic derivative of the virtual control x̄_i.

    Parameters
    ----------
    i : int
        The paper's index, ``i >= 2`` (filter i smooths x̄_i).
    tau : float
        Time constant τ_i > 0; the python-control parameter ``tau{i}``.
    name : str, optional
        Block name, default ``"filter{i}"``.

    Returns
    -------
    FirstOrderFilter
        Input ``x{i}bar``; state ``x{i}d``; outputs ``x{i}d``, ``x{i}d_dot``.

    Examples
    --------
    >>> import ftdsc_blocks as fb
    >>> f = fb.first_order_filter(2, tau=0.01)
    >>> f.input_labels, f.output_labels, f.params
    (['x2bar'], ['x2d', 'x2d_dot'], {'tau2': 0.01})
    >>> f.output(0.0, [1.0], [3.0]).tolist()    # (3 - 1) / 0.01
    [1.0, 200.0]
    """
    if isinstance(i, bool) or not isinstance(i, int) or i < 2:
        raise ValueError(f"filter index i must be an integer >= 2, got {i!r}")
    key = f"tau{i}"
    tau = _positive(key, tau)

    def updfcn(t, x, u, params):
        return [(_floats(u)[0] - _floats(x)[0]) / params[key]]

    def outfcn(t, x, u, params):
        xd = _floats(x)[0]
        return [xd, (_floats(u)[0] - xd) / params[key]]

    block = FirstOrderFilter(
        updfcn,
        outfcn,
        inputs=[f"x{i}bar"],
        states=[f"x{i}d"],
        outputs=[f"x{i}d", f"x{i}d_dot"],
        params={key: tau},
        name=name or f"filter{i}",
    )
    block.index = i
    return _takes_lists(block)
