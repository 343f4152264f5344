"""Reference generators: sources of ``x1d`` and its time derivatives.

Output names follow the signal table: ``x1d``, ``x1d_dot``, ``x1d_ddot``,
then ``x1d_d3``, ``x1d_d4``, ... for higher derivatives.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence

import control as ct

from ._checks import _finite_at, _positive, _real
from ._values import _takes_lists


def reference_signal_names(order: int) -> list[str]:
    """Names of ``x1d`` and its first ``order`` derivatives.

    >>> reference_signal_names(3)
    ['x1d', 'x1d_dot', 'x1d_ddot', 'x1d_d3']
    """
    names = ["x1d", "x1d_dot", "x1d_ddot"]
    return (names + [f"x1d_d{k}" for k in range(3, order + 1)])[: order + 1]


def _check_order(order) -> int:
    if isinstance(order, bool) or not isinstance(order, int) or order < 0:
        raise ValueError(
            f"order (number of derivatives) must be a non-negative integer, got {order!r}"
        )
    return order


def _source(outfcn, order: int, params: dict, name: str) -> ct.NonlinearIOSystem:
    block = ct.nlsys(
        None,
        outfcn,
        inputs=0,
        outputs=reference_signal_names(order),
        params=params,
        name=name,
    )
    return _takes_lists(block)


def sine_reference(
    amplitude: float = 1.0,
    frequency: float = 1.0,
    phase: float = 0.0,
    offset: float = 0.0,
    *,
    order: int = 2,
    name: str = "reference",
) -> ct.NonlinearIOSystem:
    """``x1d(t) = offset + amplitude * sin(2π frequency t + phase)``.

    Parameters
    ----------
    amplitude, frequency, phase, offset : float
        Frequency in Hz, phase in rad. ``amplitude`` and ``frequency`` are
        the python-control parameters ``ref_amplitude`` and
        ``ref_frequency``.
    order : int, optional
        How many derivatives to output (default 2: ``x1d_dot``, ``x1d_ddot``).
    name : str, optional
        Block name.

    Examples
    --------
    The reference of Example 4.1, ``sin(2πt)``, at t = 0:

    >>> import ftdsc_blocks as fb
    >>> ref = fb.sine_reference()
    >>> ref.output_labels
    ['x1d', 'x1d_dot', 'x1d_ddot']
    >>> ref.output(0.0, [], []).round(4).tolist()
    [0.0, 6.2832, -0.0]
    """
    amplitude = _real("amplitude", amplitude)
    frequency = _positive("frequency", frequency)
    phase = _real("phase", phase)
    offset = _real("offset", offset)
    order = _check_order(order)
    signs = [(1.0, 0), (1.0, 1), (-1.0, 0), (-1.0, 1)]  # d^k sin = sin, cos, -sin, -cos

    def outfcn(t, x, u, params):
        w = 2.0 * math.pi * params["ref_frequency"]
        a = params["ref_amplitude"]
        arg = w * t + phase
        trig = (math.sin(arg), math.cos(arg))
        y = []
        for k in range(order + 1):
            sign, which = signs[k % 4]
            y.append(sign * a * trig[which])
            a *= w
        y[0] += offset
        return y

    return _source(outfcn, order, {"ref_amplitude": amplitude, "ref_frequency": frequency}, name)


def constant_reference(
    value: float = 0.0, *, order: int = 2, name: str = "reference"
) -> ct.NonlinearIOSystem:
    """``x1d(t) = value`` (parameter ``ref_value``), all derivatives zero.

    With ``value = 0`` this is regulation to the origin.

    >>> import ftdsc_blocks as fb
    >>> fb.constant_reference(2.0).output(1.0, [], []).tolist()
    [2.0, 0.0, 0.0]
    """
    value = _real("value", value)
    order = _check_order(order)

    def outfcn(t, x, u, params):
        return [params["ref_value"]] + [0.0] * order

    return _source(outfcn, order, {"ref_value": value}, name)


def function_reference(
    fun: Callable[[float], float],
    derivatives: Sequence[Callable[[float], float]] = (),
    *,
    name: str = "reference",
) -> ct.NonlinearIOSystem:
    """A user's reference ``x1d = fun(t)`` with its derivatives given as functions.

    Parameters
    ----------
    fun : callable
        ``fun(t) -> float``, the reference.
    derivatives : sequence of callable
        ``[x1d', x1d'', ...]``, each ``d(t) -> float``. Their number sets
        how many derivative outputs the block has.
    name : str, optional
        Block name.

    Examples
    --------
    >>> import ftdsc_blocks as fb
    >>> ref = fb.function_reference(lambda t: t**3, [lambda t: 3 * t**2,
    ...                                              lambda t: 6 * t])
    >>> ref.output(2.0, [], []).tolist()
    [8.0, 12.0, 12.0]
    """
    if callable(derivatives):
        raise TypeError(
            "derivatives must be a sequence of callables [x1d', x1d'', ...], "
            "got a single callable; wrap it in a list"
        )
    funs = [fun, *derivatives]
    for k, f in enumerate(funs):
        if not callable(f):
            what = "fun" if k == 0 else f"derivatives[{k - 1}]"
            raise TypeError(f"{what} must be a callable of t, got {type(f).__name__}")
    for k, f in enumerate(funs):
        _finite_at("fun" if k == 0 else f"derivatives[{k - 1}]", f, 0.0, "at t = 0")

    def outfcn(t, x, u, params):
        return [float(f(t)) for f in funs]

    return _source(outfcn, len(funs) - 1, {}, name)
