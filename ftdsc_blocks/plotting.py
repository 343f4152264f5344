"""Plots of responses by signal name, in the paper's notation."""

from __future__ import annotations

from collections.abc import Mapping, Sequence

import control as ct

from .metrics import signal

#: Axis labels in the paper's notation for the usual signals.
LATEX = {
    "alpha": r"$\alpha$",
    "uncertainty_scale": r"scale of $\Delta f$",
    "e": r"$x_1 - x_{1d}$",
    "u": r"$u$",
    "x1": r"$x_1$",
    "x2": r"$x_2$",
    "x3": r"$x_3$",
    "x1d": r"$x_{1d}$",
}


def _label(name: str) -> str:
    if name in LATEX:
        return LATEX[name]
    for prefix in ("s", "y"):
        if name.startswith(prefix) and name[1:].isdigit():
            return rf"${prefix}_{{{name[1:]}}}$"
    for prefix, symbol in (("tau", r"\tau"), ("K", "K"), ("gamma", r"\gamma"), ("c", "c")):
        if name.startswith(prefix) and name[len(prefix) :].isdigit():
            return rf"${symbol}_{{{name[len(prefix) :]}}}$"
    if name.endswith("bar") and name[1:-3].isdigit():
        return rf"$\bar x_{{{name[1:-3]}}}$"
    if name.endswith("d") and name[1:-1].isdigit():
        return rf"$x_{{{name[1:-1]}d}}$"
    return name


def plot_signals(resp, names: Sequence[str], ax=None, *, title: str | None = None, **kw):
    """Plot several outputs of one response against time on one axis.

    >>> import numpy as np, control as ct
    >>> r = ct.TimeResponseData([0, 1], np.array([[0.0, 1.0], [1.0, 0.0]]),
    ...                         output_labels=["s1", "s2"], issiso=False)
    >>> ax = plot_signals(r, ["s1", "s2"])
    >>> [t.get_text() for t in ax.get_legend().get_texts()]
    ['$s_{1}$', '$s_{2}$']
    """
    import matplotlib.pyplot as plt

    ax = ax or plt.figure().add_subplot()
    for name in names:
        ax.plot(resp.time, signal(resp, name), label=_label(name), **kw)
    ax.set_xlabel("time $t$ (s)")
    ax.legend()
    ax.grid(True, alpha=0.3)
    if title:
        ax.set_title(title)
    return ax


def plot_comparison(
    responses: Mapping[str, ct.TimeResponseData],
    name: str,
    ax=None,
    *,
    title: str | None = None,
    ylim=None,
    xlim=None,
    **kw,
):
    """Plot one output of several responses (``{legend: response}``) together."""
    import matplotlib.pyplot as plt

    ax = ax or plt.figure().add_subplot()
    for legend, resp in responses.items():
        ax.plot(resp.time, signal(resp, name), label=legend, **kw)
    ax.set_xlabel("time $t$ (s)")
    ax.set_ylabel(_label(name))
    ax.legend()
    ax.grid(True, alpha=0.3)
    if ylim is not None:
        ax.set_ylim(ylim)
    if xlim is not None:
        ax.set_xlim(xlim)
    if title:
        ax.set_title(title)
    return ax


def plot_sweep(table, x: str, y: str, by: str | None = None, ax=None, *, logy=False, title=None):
    """A metric of a sweep against one factor, a line per value of ``by``.

    >>> import pandas as pd
    >>> t = pd.DataFrame({"tau2": [0.01, 0.005, 0.01, 0.005], "alpha": [0.6, 0.6, 0.8, 0.8],
    ...                   "max_error": [0.02, 0.015, 0.018, 0.012]})
    >>> ax = plot_sweep(t, "tau2", "max_error", by="alpha")
    >>> len(ax.get_lines())
    2
    """
    import matplotlib.pyplot as plt

    ax = ax or plt.figure().add_subplot()
    groups = [(None, table)] if by is None else table.groupby(by)
    for value, sub in groups:
        sub = sub.sort_values(x)
        label = None if by is None else f"{_label(by)} = {value:g}"
        ax.plot(sub[x], sub[y], "o-", label=label)
    ax.set_xlabel(_label(x))
    ax.set_ylabel(y.replace("_", " "))
    if logy:
        ax.set_yscale("log")
    if by is not None:
        ax.legend()
    ax.grid(True, alpha=0.3)
    if title:
        ax.set_title(title)
    return ax


def plot_robustness_map(table, x: str, y: str, value: str, ax=None, *, title=None):
    """A heat map of ``value`` (mean over repeated runs) over two factors of a sweep."""
    import matplotlib.pyplot as plt

    ax = ax or plt.figure().add_subplot()
    pivot = table.pivot_table(index=y, columns=x, values=value, aggfunc="mean")
    mesh = ax.pcolormesh(pivot.columns, pivot.index, pivot.values, shading="nearest")
    ax.figure.colorbar(mesh, ax=ax, label=value.replace("_", " "))
    ax.set_xlabel(_label(x))
    ax.set_ylabel(_label(y))
    if title:
        ax.set_title(title)
    return ax
