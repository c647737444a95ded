"""sweep_map: a sweep drawn over its own swept axes, by outcome word or by any summary.

Two swept axes give an image (or a scatter where the rows are not a full grid), one a line,
three a row of facets over the third. `field=None` colours each row by what happened to it, in
the words of `SweepResult.outcome_counts` and the command's JSON; a summary name gives a
continuous colour map with a colour bar in its unit (a log scale where the values span more
than two decades) and marks the rows that stopped before t1.
"""

import dataclasses
import math
import warnings

import matplotlib
import numpy as np
from matplotlib.colors import ListedColormap, LogNorm, Normalize
from matplotlib.figure import Figure
from matplotlib.lines import Line2D
from matplotlib.patches import Patch

from .._core.status import OUTCOME_WORDS, Status
from .._sweep.result import SweepResult
from .units import axis_label

FACETS_PER_ROW = 4


def sweep_fields(result: SweepResult) -> list[str]:
    """The names `sweep_map` can colour a sweep by: its solve fields and its model's summaries."""
    return ["t_end", "num_steps", *result.summaries]


def _words(result: SweepResult, model) -> np.ndarray:
    """The outcome word of each row: `result.outcomes(model)`, or from the status alone."""
    if model is not None:
        return np.asarray(result.outcomes(model)).astype(str)
    codes = np.asarray(result.status)
    return np.array([OUTCOME_WORDS.get(Status(int(c)), "reaches t1") for c in codes], str)


def _chosen_axes(result: SweepResult, x, y) -> list[str]:
    """The swept names in plotting order: x, then y, then the facet axis."""
    names = list(result.axes)

    def find(name):
        for candidate in (name, f"{name}0"):
            if candidate in names:
                return candidate
        raise ValueError(f"{name!r} is not a swept axis of this sweep; its axes are {names}.")

    chosen = [find(name) for name in (x, y) if name is not None]
    rest = [name for name in names if name not in chosen]
    order = chosen + rest
    if not order:
        raise ValueError("the sweep varies no input: there is no axis to draw it over.")
    if len(order) > 3:
        raise ValueError(f"sweep_map draws up to three swept axes (x, y, facets), got {names}.")
    return order


def _grid(columns: list[np.ndarray]):
    """The sorted values of each column and each row's index along them, or None if the rows
    are not exactly the Cartesian product of those values."""
    uniques = [np.unique(c) for c in columns]
    shape = tuple(u.size for u in uniques)
    index = tuple(np.searchsorted(u, c) for u, c in zip(uniques, columns, strict=True))
    flat = np.ravel_multi_index(index, shape)
    if math.prod(shape) != columns[0].size or np.unique(flat).size != flat.size:
        return None
    return uniques, index


def _colouring(result: SweepResult, field, model, units):
    """(values per row, cmap, norm, colour-bar label or None, legend handles)."""
    if field is None:
        words = _words(result, model)
        names = sorted(set(words.tolist()))
        colours = matplotlib.colormaps["tab10"].colors
        cmap = ListedColormap([colours[i % 10] for i in range(len(names))])
        norm = Normalize(-0.5, len(names) - 0.5)
        handles = [Patch(color=cmap(i), label=n) for i, n in enumerate(names)]
        return np.searchsorted(names, words).astype(float), cmap, norm, None, handles
    if field not in sweep_fields(result):
        raise ValueError(f"no field {field!r} in this sweep; choose one of {sweep_fields(result)}.")
    values = np.asarray(getattr(result, field), dtype=float)
    finite = values[np.isfinite(values)]
    positive = finite.size > 0 and finite.min() > 0
    if positive and finite.max() / finite.min() > 100:
        norm = LogNorm(finite.min(), finite.max())
    else:
        norm = Normalize(*(finite.min(), finite.max()) if finite.size else (0, 1))
    cmap = matplotlib.colormaps["viridis"].with_extremes(bad="0.85")
    return values, cmap, norm, axis_label(field, units, result.units), []


def _draw_panel(ax, columns, values, early, cmap, norm, categorical):
    """One panel: an image over a grid of two axes, a scatter otherwise, a line for one axis.
    Rows that stopped early are marked with black crosses on a continuous map."""
    if len(columns) == 1:
        order = np.argsort(columns[0])
        ax.plot(columns[0][order], values[order], "-", color="0.6", lw=0.8, zorder=1)
        ax.scatter(columns[0], values, c=values, cmap=cmap, norm=norm, s=25, zorder=2)
        if not categorical and early.any():
            ax.plot(columns[0][early], values[early], "kx", ms=7, zorder=3)
        return None
    grid = _grid(columns)
    if grid is None:
        image = ax.scatter(*columns, c=values, cmap=cmap, norm=norm, s=30)
    else:
        (xs, ys), index = grid
        cells = np.full((xs.size, ys.size), np.nan)
        cells[index] = values
        image = ax.pcolormesh(xs, ys, cells.T, cmap=cmap, norm=norm, shading="nearest")
    if not categorical and early.any():
        ax.plot(columns[0][early], columns[1][early], "kx", ms=6, mew=1.2)
    return image


def _layout(facets: int):
    """A figure and its panels: one, or a row (wrapped after four) of facets sharing axes."""
    cols = min(facets, FACETS_PER_ROW)
    rows = -(-facets // cols)
    size = (6.4, 4.8) if facets == 1 else (1.6 + 3.4 * cols, 0.9 + 3.2 * rows)
    fig = Figure(figsize=size, layout="constrained")
    axes = fig.subplots(rows, cols, squeeze=False, sharex=True, sharey=True)
    for ax in axes.flat[facets:]:
        ax.set_visible(False)
    return fig, list(axes.flat[:facets])


def _label_panel(ax, labels, field, bar_label, handles, norm) -> None:
    ax.set_xlabel(labels[0])
    if len(labels) > 1:
        ax.set_ylabel(labels[1])
    elif field is None:  # one axis, by outcome: the words on the value axis
        ax.set_yticks(range(len(handles)), [h.get_label() for h in handles])
        ax.set_ylim(-0.5, len(handles) - 0.5)
        ax.set_ylabel("outcome")
    else:
        ax.set_ylabel(bar_label)
        ax.set_yscale("log" if isinstance(norm, LogNorm) else "linear")


def _plot(result, names, labels, field, model, units, title, curves) -> Figure:
    """Draw `result` over its swept coordinates `names` (x, y, facets), labelled `labels`."""
    columns = [np.asarray(result.axes[name], dtype=float) for name in names]
    values, cmap, norm, bar_label, handles = _colouring(result, field, model, units)
    early = np.asarray(result.status) != Status.SUCCESS
    drawn = columns[:2]
    facet_values = np.unique(columns[2]) if len(columns) == 3 else [None]
    fig, panels = _layout(len(facet_values))
    image, curve_handles = None, []
    for ax, value in zip(panels, facet_values, strict=True):
        rows = np.ones(len(values), bool) if value is None else columns[2] == value
        picked = [c[rows] for c in drawn]
        image = _draw_panel(ax, picked, values[rows], early[rows], cmap, norm, field is None)
        if value is not None:
            name, unit = labels[2].rsplit(" [", 1)
            ax.set_title(f"{name} = {value:.4g} [{unit}", fontsize="medium")
        for xs, ys, label in curves:
            (line,) = ax.plot(xs, ys, "k", lw=1.5, label=label)
        curve_handles = [line for line in ax.lines if line.get_label() in {c[2] for c in curves}]
        _label_panel(ax, labels[: len(drawn)], field, bar_label, handles, norm)
        if len(panels) > 1:
            ax.label_outer()  # the shared axes labelled once, on the outer panels
    legend = (handles if field is None else []) + curve_handles
    if field is not None and early.any():
        legend.append(Line2D([], [], ls="", marker="x", color="k", label="stopped before t1"))
    if field is not None and image is not None:
        fig.colorbar(image, ax=panels, label=bar_label, shrink=0.9)
    if legend:
        fig.legend(handles=legend, loc="outside right upper", fontsize="small", frameon=False)
    what = "outcome of each trajectory" if field is None else bar_label.rsplit(" [", 1)[0]
    fig.suptitle(title or f"sweep: {what}", fontsize="medium")
    return fig


def sweep_map(
    result, field: str | None = None, *legacy, x: str | None = None, y: str | None = None,
    model=None, units: dict[str, str] | None = None, title: str | None = None, curves=(),
    **legacy_keywords,
) -> Figure:  # fmt: skip
    """A sweep drawn over its swept axes (`SweepResult.axes`), coloured by outcome or a summary.

    **Arguments:**
    - `result`: the `SweepResult` (in memory or loaded from its store).
    - `field`: None colours each row by its outcome word (categorical: "reaches t1", "falls
      in", ...; with `model`, `result.outcomes(model)`, the words of `outcome_counts`); a
      summary name (`rho_max`, `t_end`, `energy_drift`, `num_steps`, ... see `sweep_fields`) a
      continuous map with a colour bar in its unit, log-scaled where it spans decades, and the
      rows that stopped before t1 crossed.
    - `x`, `y`: the swept names on the horizontal and vertical axes (`"ydot"` or `"ydot0"`,
      `"surface.a"`); by default the sweep's order. One swept axis gives a line, two an image,
      a third a row of facets.
    - `model`: the swept model, for the physical outcome words of a polar sweep.
    - `units`: name -> unit for names whose unit the sweep does not know (a `HeightField`'s
      parameters); any other unknown unit reads `[?]`.
    - `title`; `curves`, (xs, ys, label) triples drawn on top, e.g. an analytic separatrix.

    **Returns:** the figure. The old form `sweep_map(x_values, y_values, result, ...)` still
    works, with a DeprecationWarning.
    """
    if not isinstance(result, SweepResult):
        return _legacy(result, field, *legacy, title=title, curves=curves, model=model,
                       **legacy_keywords)  # fmt: skip
    if legacy or legacy_keywords:
        raise TypeError(f"sweep_map got unexpected arguments {legacy or list(legacy_keywords)}.")
    names = _chosen_axes(result, x, y)
    labels = [axis_label(name, units, result.units) for name in names]
    return _plot(result, names, labels, field, model, units, title, curves)


def _legacy(x, y, result, title=None, curves=(), xlabel="x", ylabel="y", model=None):
    """`sweep_map(x, y, result, ...)` of before: the grid's axes given again (x slowest)."""
    warnings.warn(
        "sweep_map(x, y, result) is deprecated: the result knows its swept axes; call "
        "sweep_map(result, field=None, x=..., y=...).",
        DeprecationWarning,
        stacklevel=3,
    )
    columns = [c.ravel() for c in np.meshgrid(np.ravel(x), np.ravel(y), indexing="ij")]
    if columns[0].size != len(result):
        raise ValueError(f"x and y span {columns[0].size} rows, the result has {len(result)}.")
    labels = [label if "[" in label else f"{label} [?]" for label in (xlabel, ylabel)]
    axes = dict(zip(("x", "y"), columns, strict=True))
    stand_in = dataclasses.replace(result, axes=axes)
    return _plot(stand_in, ["x", "y"], labels, None, model, None, title, curves)
