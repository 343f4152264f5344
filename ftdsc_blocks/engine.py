"""A block diagram compiled once into a flat right-hand side.

python-control 0.10 evaluates an `InterconnectedSystem` by a fixed-point
sweep: every right-hand-side call evaluates every block's output up to
(number of blocks + 1) times, with dense matrix products between sweeps,
and a nested interconnect repeats the sweep inside each of those calls.
That is what makes a diagram of small blocks about 20 times slower than
the same equations written as one function.

`compile_diagram` reads the diagram once instead: it flattens nested
interconnects into their leaf blocks, composes the connection matrices, and
orders the leaves so that each output is computed exactly once per call,
after the outputs it depends on. Each leaf is still evaluated by its own
python-control functions (``_out``/``_rhs`` with its current parameters),
so there is no second way to describe a block.

Relied-on internals of python-control 0.10 (`InterconnectedSystem`):
``syslist``, ``connect_map`` (subsystem inputs x subsystem outputs),
``input_map`` (subsystem inputs x system inputs), ``output_map`` (system
outputs x [subsystem outputs, subsystem inputs]), ``state_offset``; and of
`NonlinearIOSystem`: ``_out(t, x, u)``/``_rhs(t, x, u)`` using the
parameters last set by ``_update_params``.
"""

from __future__ import annotations

from dataclasses import dataclass

import control as ct
import numpy as np
from scipy.linalg import block_diag

from ._values import _is_list_block
from .filters import FirstOrderFilter
from .model import StrictFeedbackPlant


class NotCompilable(ValueError):
    """The diagram has a structure the compiler does not handle (e.g. an algebraic loop)."""


@dataclass
class _Leaf:
    sys: ct.InputOutputSystem
    xs: slice  # its states in the flat state vector
    ys: slice  # its outputs in the vector of all leaf outputs
    us: slice  # its inputs in the vector of all leaf inputs


def _flatten(sys):
    """Leaves of a diagram and the linear maps between them.

    Returns ``(leaves, A, B, C, D)``: the inputs of all leaves are
    ``A @ Y + B @ u`` and the diagram's outputs ``C @ Y + D @ u``, where Y
    stacks every leaf's outputs and u is the diagram's input.
    """
    if isinstance(sys, ct.StateSpace) or not isinstance(sys, ct.InterconnectedSystem):
        if sys.nstates is None or sys.ninputs is None or sys.noutputs is None:
            raise NotCompilable(f"block {sys.name} does not declare its signal sizes")
        return (
            [sys],
            np.zeros((sys.ninputs, sys.noutputs)),
            np.eye(sys.ninputs),
            np.eye(sys.noutputs),
            np.zeros((sys.noutputs, sys.ninputs)),
        )
    parts = [_flatten(sub) for sub in sys.syslist]
    leaves = [leaf for p in parts for leaf in p[0]]
    A_in = block_diag(*[p[1] for p in parts])
    B_in = block_diag(*[p[2] for p in parts])
    C_sub = block_diag(*[p[3] for p in parts])
    D_sub = block_diag(*[p[4] for p in parts])
    conn, inmap = sys.connect_map, sys.input_map
    nout_sub = conn.shape[1]
    # subsystem inputs U = conn (C_sub Y + D_sub U) + inmap u
    M = np.eye(conn.shape[0]) - conn @ D_sub
    if np.linalg.matrix_rank(M) < M.shape[0]:
        raise NotCompilable(f"algebraic loop through the inputs of {sys.name}")
    U_of_Y = np.linalg.solve(M, conn @ C_sub)
    U_of_u = np.linalg.solve(M, inmap)
    A = A_in + B_in @ U_of_Y
    B = B_in @ U_of_u
    om_y, om_u = sys.output_map[:, :nout_sub], sys.output_map[:, nout_sub:]
    Y_sub_of_Y = C_sub + D_sub @ U_of_Y
    C = om_y @ Y_sub_of_Y + om_u @ U_of_Y
    D = om_y @ D_sub @ U_of_u + om_u @ U_of_u
    return leaves, A, B, C, D


def _has_feedthrough(sys, rng) -> bool:
    """Whether a leaf's outputs may depend on its inputs directly.

    Known for this library's blocks and for state-space blocks (D != 0). A
    stateful block of another origin is probed: its output is evaluated at
    three random states, each with two random inputs; if it never changes,
    the block is taken to read its state only. A wrong "no" would show as a
    difference to python-control's own evaluation, which the tests compare.
    """
    if isinstance(sys, StrictFeedbackPlant):
        return False
    if isinstance(sys, ct.StateSpace):
        return bool(np.any(np.asarray(sys.D) != 0))
    if sys.ninputs == 0 or isinstance(sys, FirstOrderFilter) or sys.nstates == 0:
        return sys.ninputs > 0
    # Another stateful block: probe whether varying u moves its outputs.
    try:
        for _ in range(3):
            x = rng.normal(size=sys.nstates)
            y0 = sys._out(0.0, x, rng.normal(size=sys.ninputs))
            y1 = sys._out(0.0, x, rng.normal(size=sys.ninputs))
            if not np.array_equal(y0, y1):
                return True
    except Exception:
        return True
    return False


class CompiledDiagram:
    """Flat ``rhs(t, x, u)`` and ``out(t, x, u)`` of a diagram, one pass per call.

    The evaluation order is unrolled into the source of one Python function
    per entry point, generated once: each leaf's output is computed exactly
    once per call, from the outputs it reads.
    """

    def __init__(self, sys: ct.InputOutputSystem):
        if not ct.isctime(sys):
            raise NotCompilable("only continuous-time diagrams are compiled")
        blocks, A, B, C, D = _flatten(sys)
        leaves, x0, y0, u0 = [], 0, 0, 0
        for block in blocks:
            leaves.append(
                _Leaf(
                    block,
                    slice(x0, x0 + block.nstates),
                    slice(y0, y0 + block.noutputs),
                    slice(u0, u0 + block.ninputs),
                )
            )
            x0, y0, u0 = x0 + block.nstates, y0 + block.noutputs, u0 + block.ninputs
        if x0 != sys.nstates:
            raise NotCompilable("state count of the leaves does not match the diagram")
        self.leaves = leaves
        self.order, feeds = _evaluation_order(leaves, A, np.random.default_rng(0))
        self._bind, self._own, self.source = _generate(leaves, self.order, feeds, A, B, C, D)

    def bind(self):
        """``(rhs, out)`` with every block's current parameters bound in.

        python-control replaces a block's ``_current_params`` on every
        ``_update_params``; binding them once per simulation spares a lookup
        per block and per call, and keeps a run's parameters fixed.
        """
        return self._bind(*[leaf.sys._current_params for leaf in self._own])

    def rhs(self, t, x, u):
        """Right-hand side with the blocks' current parameters."""
        return self.bind()[0](t, x, u)

    def out(self, t, x, u):
        """Outputs with the blocks' current parameters."""
        return self.bind()[1](t, x, u)


def _generate(leaves, order, feeds, A, B, C, D):
    """Source of the flat functions, compiled once with the leaves bound as constants.

    Values pass between blocks as Python lists of floats (see
    `ftdsc_blocks._values`); a block of another origin gets arrays and its
    results are turned into lists.
    """
    env = {"np": np, "E": np.zeros(0), "C": C, "D": D}
    owner = {}  # index into all leaf outputs -> (leaf number, local index)
    for k, leaf in enumerate(leaves):
        for m in range(leaf.sys.noutputs):
            owner[leaf.ys.start + m] = (k, m)
    own = [_is_list_block(leaf.sys) for leaf in leaves]
    small_lti = [_is_small_lti(leaf.sys) for leaf in leaves]
    lists = [a or b for a, b in zip(own, small_lti)]  # blocks that take and give lists

    def inputs(k, leaf):
        if leaf.sys.ninputs == 0:
            return "[]" if lists[k] else "E"
        rows, ext = A[leaf.us], B[leaf.us]
        if not np.any(ext) and np.all((rows == 0) | (rows == 1)) and np.all(rows.sum(1) == 1):
            src = [owner[j] for j in np.argmax(rows, axis=1)]
            j, m = src[0]
            if src == [(j, m + d) for d in range(len(src))]:  # a run of one block's outputs
                items = f"y{j}[{m}:{m + len(src)}]"
            else:
                items = "[" + ", ".join(f"y{j}[{m}]" for j, m in src) + "]"
            return items if lists[k] else f"np.array({items})"
        env[f"A{k}"], env[f"B{k}"] = rows, ext
        return f"(A{k} @ Y() + B{k} @ u)"

    def state(k, leaf):
        a, b = leaf.xs.start, leaf.xs.stop
        if lists[k]:
            return f"xl[{a}:{b}]" if leaf.sys.nstates else "[]"
        return f"x[{a}:{b}]" if leaf.sys.nstates else "E"

    body = ["    xl = x.tolist()"]
    for leaf in order:
        k = leaves.index(leaf)
        sys = leaf.sys
        env[f"s{k}"] = sys
        if feeds[k]:
            body.append(f"    u{k} = {inputs(k, leaf)}")
            u_k = f"u{k}"
        else:  # its outputs do not read its inputs, which may not be computed yet
            env[f"z{k}"] = [0.0] * sys.ninputs if lists[k] else np.zeros(sys.ninputs)
            u_k = f"z{k}"
        if small_lti[k]:
            call = _linear(sys.C, sys.D if feeds[k] else None, leaf.xs.start, u_k)
        elif isinstance(sys, ct.StateSpace):
            env[f"c{k}"] = np.asarray(sys.C, float)
            call = f"c{k} @ {state(k, leaf)}"
            if feeds[k]:
                env[f"d{k}"] = np.asarray(sys.D, float)
                call += f" + d{k} @ {u_k}"
            call = f"({call}).tolist()"
        elif own[k]:
            env[f"o{k}"] = sys.outfcn
            call = f"o{k}(t, {state(k, leaf)}, {u_k}, p{k})"
        else:
            call = f"s{k}._out(t, {state(k, leaf)}, {u_k}).tolist()"
        body.append(f"    y{k} = {call}")
    outputs = "np.array(" + " + ".join(f"y{k}" for k in range(len(leaves))) + ")"
    # Y() is needed only by blocks wired through a general linear map
    head = [f"    def Y(): return {outputs}"] if any(k.startswith("A") for k in env) else []

    derivs = []  # stateful leaves in state order: their derivatives concatenate to dx
    for k, leaf in enumerate(leaves):
        sys = leaf.sys
        if not sys.nstates:
            continue
        u_k = f"u{k}" if feeds[k] else inputs(k, leaf)  # computed above if it feeds through
        if small_lti[k]:
            derivs.append(_linear(sys.A, sys.B, leaf.xs.start, u_k))
        elif isinstance(sys, ct.StateSpace):
            env[f"a{k}"], env[f"b{k}"] = np.asarray(sys.A, float), np.asarray(sys.B, float)
            derivs.append(f"(a{k} @ {state(k, leaf)} + b{k} @ {u_k}).tolist()")
        elif own[k]:
            env[f"f{k}"] = sys.updfcn
            derivs.append(f"f{k}(t, {state(k, leaf)}, {u_k}, p{k})")
        else:
            derivs.append(f"s{k}._rhs(t, {state(k, leaf)}, {u_k}).tolist()")
    dx = "np.array(" + " + ".join(derivs) + ")" if derivs else "E"

    own_leaves = [leaf for k, leaf in enumerate(leaves) if own[k]]
    args = ", ".join(f"p{leaves.index(leaf)}" for leaf in own_leaves)
    lines = [
        "def rhs(t, x, u):",
        *head,
        *body,
        f"    return {dx}",
        "def out(t, x, u):",
        *head,
        *body,
        f"    y = C @ {outputs}",
        "    return y + D @ u" if np.any(D) else "    return y",
        "return rhs, out",
    ]
    source = f"def bind({args}):\n" + "\n".join("    " + line for line in lines)
    namespace = dict(env)
    exec(compile(source, "<compiled diagram>", "exec"), namespace)  # noqa: S102
    return namespace["bind"], own_leaves, source


_SMALL = 8  # state-space blocks up to this size become arithmetic on floats


def _is_small_lti(sys) -> bool:
    return isinstance(sys, ct.StateSpace) and max(sys.nstates, sys.ninputs, sys.noutputs) <= _SMALL


def _linear(M, N, x0: int, u: str) -> str:
    """Source of the list ``M @ x[x0:] + N @ u`` with the nonzero coefficients written out."""
    M = np.atleast_2d(np.asarray(M, dtype=float))
    N = None if N is None else np.atleast_2d(np.asarray(N, dtype=float))

    def term(coef, var):
        return var if coef == 1.0 else f"{float(coef)!r} * {var}"

    rows = []
    for i in range(M.shape[0]):
        terms = [term(M[i, j], f"xl[{x0 + j}]") for j in range(M.shape[1]) if M[i, j]]
        if N is not None:
            terms += [term(N[i, j], f"{u}[{j}]") for j in range(N.shape[1]) if N[i, j]]
        rows.append(" + ".join(terms) or "0.0")
    return "[" + ", ".join(rows) + "]"


def _evaluation_order(leaves, A, rng):
    """Leaves ordered so that every output is computed after what it reads."""
    feeds = [_has_feedthrough(leaf.sys, rng) for leaf in leaves]
    owner = np.empty(A.shape[1], dtype=int)
    for k, leaf in enumerate(leaves):
        owner[leaf.ys] = k
    needs = [
        set(owner[np.flatnonzero(np.any(A[leaf.us] != 0, axis=0))]) if feeds[k] else set()
        for k, leaf in enumerate(leaves)
    ]
    order, done = [], set()
    while len(order) < len(leaves):
        ready = [k for k in range(len(leaves)) if k not in done and needs[k] <= done]
        if not ready:
            names = [leaves[k].sys.name for k in range(len(leaves)) if k not in done]
            raise NotCompilable(f"algebraic loop among blocks {names}")
        for k in ready:
            order.append(leaves[k])
            done.add(k)
    return order, feeds


def compile_diagram(sys: ct.InputOutputSystem) -> CompiledDiagram:
    """Compile a python-control system (nested interconnects included).

    Raises `NotCompilable` for structures it does not handle; `simulate`
    then falls back to python-control's own evaluation.
    """
    return CompiledDiagram(sys)
