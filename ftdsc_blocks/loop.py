"""Closed loops wired by signal name, and their consistent initial states."""

from __future__ import annotations

import re
from collections.abc import Iterator, Mapping, Sequence

import control as ct
import numpy as np

from .filters import FirstOrderFilter
from .model import StrictFeedbackPlant

_STATE = re.compile(r"x(\d+)$")


def _state_signals(labels) -> list[int]:
    """Indices k of the signals named ``x{k}`` among ``labels``."""
    return sorted(int(m.group(1)) for m in map(_STATE.match, labels) if m)


def closed_loop(
    plant: ct.NonlinearIOSystem,
    controller: ct.NonlinearIOSystem,
    reference: ct.NonlinearIOSystem | None = None,
    *,
    name: str = "loop",
) -> ct.InterconnectedSystem:
    """Connect plant, controller and reference by signal name.

    Parameters
    ----------
    plant : control.NonlinearIOSystem
        Input ``u``, outputs ``x1..xn`` (e.g. from `plant`).
    controller : control.NonlinearIOSystem
        Inputs ``x1..xn`` and the reference signals it needs; output ``u``.
        Its other outputs (FTDSC's ``s_i``, ``x_id``, ...) become outputs of
        the loop.
    reference : control.NonlinearIOSystem, optional
        A source of ``x1d`` and derivatives. None for a regulator that takes
        no reference (then ``e = x1``).
    name : str, optional
        Name of the loop (default ``"loop"``).

    Returns
    -------
    control.InterconnectedSystem
        No inputs; outputs ``x1..xn``, ``u``, ``e`` (= x1 - x1d), the
        reference signals, then the controller's internal signals.

    Raises
    ------
    ValueError
        If the controller was built for another order than the plant, or
        needs a signal that neither plant nor reference provides.

    Examples
    --------
    >>> import ftdsc_blocks as fb
    >>> model = fb.StrictFeedbackModel(order=2)
    >>> loop = fb.closed_loop(
    ...     fb.plant(model),
    ...     fb.ftdsc_controller(model, K=[1, 10], gamma=[1, 50], alpha=0.8, tau=0.01),
    ...     fb.constant_reference(0.0))
    >>> loop.output_labels[:5]
    ['x1', 'x2', 'u', 'e', 'x1d']
    """
    for role, sys in (("plant", plant), ("controller", controller), ("reference", reference)):
        if sys is not None and not isinstance(sys, ct.InputOutputSystem):
            raise TypeError(f"{role} must be a python-control I/O system, got {type(sys).__name__}")
    n_plant = _state_signals(plant.output_labels)
    if "u" not in plant.input_labels or not n_plant:
        raise ValueError(
            f"plant must have input 'u' and outputs 'x1'..'xn'; it has inputs "
            f"{plant.input_labels} and outputs {plant.output_labels}"
        )
    n = max(n_plant)
    if n_plant != list(range(1, n + 1)):
        raise ValueError(f"plant outputs must be x1..x{n}, got {plant.output_labels}")
    n_ctrl = _state_signals(controller.input_labels)
    if n_ctrl != n_plant:
        raise ValueError(
            f"controller reads states {[f'x{k}' for k in n_ctrl]} but the plant has "
            f"order {n} (x1..x{n}): the controller was built for another order"
        )
    if "u" not in controller.output_labels:
        raise ValueError(f"controller must output 'u', got {controller.output_labels}")
    ref_signals = [] if reference is None else list(reference.output_labels)
    missing = [s for s in controller.input_labels if not _STATE.match(s) and s not in ref_signals]
    if missing:
        raise ValueError(
            f"controller needs {missing}, which the reference does not provide "
            f"(it provides {ref_signals}); build the reference with a larger order"
        )
    syslist = [plant, controller] + ([] if reference is None else [reference])
    states = [f"x{k}" for k in range(1, n + 1)]
    internal = [s for s in controller.output_labels if s != "u"]
    error = (
        f"{plant.name}.x1" if reference is None else [f"{plant.name}.x1", f"-{reference.name}.x1d"]
    )
    ref_outputs = [] if reference is None else [f"{reference.name}.{s}" for s in ref_signals]
    outlist = (
        [f"{plant.name}.{s}" for s in states]
        + [f"{controller.name}.u", error]
        + ref_outputs
        + [f"{controller.name}.{s}" for s in internal]
    )
    outputs = states + ["u", "e"] + ref_signals + internal
    return ct.interconnect(syslist, inplist=[], outlist=outlist, outputs=outputs, name=name)


def _leaves(sys: ct.InputOutputSystem, offset: int = 0):
    """Every leaf block of a (nested) diagram with its state offset, without evaluating it."""
    if isinstance(sys, ct.InterconnectedSystem):
        for k, sub in enumerate(sys.syslist):
            yield from _leaves(sub, offset + sys.state_offset[k])
    else:
        yield sys, offset


def _plant_block(loop: ct.InputOutputSystem) -> tuple[StrictFeedbackPlant, int]:
    """The one `plant` block of a loop and the offset of its states."""
    plants = [(b, off) for b, off in _leaves(loop) if isinstance(b, StrictFeedbackPlant)]
    if len(plants) != 1:
        raise ValueError(f"the loop must contain exactly one plant block, found {len(plants)}")
    return plants[0]


def _leaf_blocks(
    sys: ct.InputOutputSystem, t: float, x: np.ndarray, u: np.ndarray, offset: int = 0
) -> Iterator[tuple[ct.InputOutputSystem, int, np.ndarray]]:
    """Every leaf block of a (nested) diagram with its state offset and inputs.

    Relies on python-control 0.10 internals of `InterconnectedSystem`:
    ``syslist``, ``state_offset``, ``input_offset`` and
    ``_compute_static_io(t, x, u)``, which returns the vector of every
    subsystem's inputs (in ``syslist`` order) at the given state.
    """
    if isinstance(sys, ct.InterconnectedSystem):
        ulist, _ = sys._compute_static_io(t, x, u)
        for k, sub in enumerate(sys.syslist):
            xo, uo = sys.state_offset[k], sys.input_offset[k]
            yield from _leaf_blocks(
                sub,
                t,
                x[xo : xo + sub.nstates],
                ulist[uo : uo + sub.ninputs],
                offset + xo,
            )
    else:
        yield sys, offset, u


def initial_state(
    loop: ct.InputOutputSystem,
    plant: Sequence[float] | None = None,
    *,
    states: Mapping[str, float] | None = None,
    params: Mapping[str, float] | None = None,
    t0: float = 0.0,
) -> np.ndarray:
    """The full initial state of a loop, every filter started on its input.

    Sets the plant's states, then each filter state to its input,
    ``x_id(0) = x̄_i(0)`` (eq. 15, 19, 23, 27), in the order the filters
    depend on each other. Works for any diagram containing this library's
    blocks, nested or wired by hand with `control.interconnect`.

    Parameters
    ----------
    loop : control.InputOutputSystem
        The closed loop (or any diagram).
    plant : sequence of float, optional
        Initial ``x1..xn`` of the `plant` block in the loop.
    states : mapping, optional
        Overrides by state label (``"ftdsc_filter2_x2d"``) or by its last
        part (``"x2d"``), for filters and any other block. An overridden
        filter is not moved to its input.
    params : mapping, optional
        Parameter values to evaluate the filter inputs with (as for
        `simulate`).
    t0 : float, optional
        Initial time (default 0).

    Returns
    -------
    ndarray
        Initial state in the order of ``loop.state_labels``.

    Examples
    --------
    >>> import ftdsc_blocks as fb
    >>> loop = fb.paper.example_42("ftdsc").loop      # K1 = gamma1 = 1
    >>> loop.state_labels
    ['plant_x1', 'plant_x2', 'ftdsc_filter2_x2d']
    >>> fb.initial_state(loop, plant=[1.0, 0.0]).tolist()  # x2d = -K1 - gamma1
    [1.0, 0.0, -2.0]
    """
    if not isinstance(loop, ct.InputOutputSystem):
        raise TypeError(f"loop must be a python-control I/O system, got {type(loop).__name__}")
    labels = list(loop.state_labels)
    x = np.zeros(loop.nstates)
    u = np.zeros(loop.ninputs)
    loop._update_params(dict(params or {}))

    if plant is not None:
        block, off = _plant_block(loop)
        values = np.asarray(plant, dtype=float).reshape(-1)
        if values.size != block.nstates:
            raise ValueError(
                f"plant must have {block.nstates} initial values (x1..x{block.nstates}), "
                f"got {values.size}"
            )
        x[off : off + block.nstates] = values

    fixed = set()
    for key, value in (states or {}).items():
        matches = [k for k, lbl in enumerate(labels) if lbl == key or lbl.endswith("_" + key)]
        if len(matches) != 1:
            raise ValueError(
                f"states key {key!r} matches {len(matches)} states of {labels}; "
                "use a full state label"
            )
        x[matches[0]] = value
        fixed.add(matches[0])

    n_filters = sum(isinstance(b, FirstOrderFilter) for b, _ in _leaves(loop))
    for _ in range(n_filters + 1):
        before = x.copy()
        for block, off, block_u in _leaf_blocks(loop, t0, x, u):
            if isinstance(block, FirstOrderFilter) and off not in fixed:
                x[off] = block_u[0]
        if np.array_equal(before, x):
            break
    if not np.all(np.isfinite(x)):
        raise ValueError(f"initial state is not finite: {dict(zip(labels, x))}")
    return x
