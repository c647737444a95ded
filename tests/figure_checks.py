"""What a readable figure is, checked on the drawn figure: every axis labelled (with a unit in
brackets where it has ticks), no two tick labels overlapping, and no legend over data (a legend
inside axes holds none of their points; a figure legend lies outside every axes)."""

import itertools

import numpy as np
from matplotlib.backends.backend_agg import FigureCanvasAgg


def drawn(fig):
    FigureCanvasAgg(fig).draw()
    return fig


def _axes_of(fig):
    return [ax for ax in fig.axes if ax.get_visible()]


def _axis_objects(ax):
    return [ax.xaxis, ax.yaxis] + ([ax.zaxis] if ax.name == "3d" else [])


def _shown_tick_labels(axis):
    """The tick labels an axis drew: those with text at ticks inside its view interval, read
    from its ticks as drawn (`get_ticklabels` would first move a 3-D axis's labels back)."""
    low, high = sorted(axis.get_view_interval())
    slack = 1e-9 * max(abs(low), abs(high), 1e-300)
    shown = []
    for locs, ticks in (
        (axis.get_majorticklocs(), axis.majorTicks),
        (axis.get_minorticklocs(), axis.minorTicks),
    ):
        for loc, tick in zip(locs, ticks, strict=False):
            label = tick.label1
            inside = low - slack <= loc <= high + slack
            if inside and label.get_visible() and label.get_text().strip():
                shown.append(label)
    return shown


def _tick_boxes(fig):
    renderer = fig.canvas.get_renderer()
    return [
        (label.get_text(), label.get_window_extent(renderer))
        for ax in _axes_of(fig)
        for axis in _axis_objects(ax)
        for label in _shown_tick_labels(axis)
    ]


def overlapping_tick_labels(fig) -> list[tuple[str, str]]:
    """The pairs of tick labels (anywhere in the figure) whose boxes intersect."""
    return [
        (a, b)
        for (a, box_a), (b, box_b) in itertools.combinations(_tick_boxes(fig), 2)
        if box_a.overlaps(box_b) and box_a.width > 0 and box_b.width > 0
    ]


def _numeric(text: str) -> bool:
    try:
        float(text.replace("\N{MINUS SIGN}", "-").replace("$", "").split("^")[0].strip())
    except ValueError:
        return "10^" in text.replace("{", "")  # a log axis's $\mathdefault{10^{-3}}$
    return True


def unlabelled_axes(fig) -> list[str]:
    """The axes (by title) with ticks but no label, or numeric ticks and no unit in brackets."""
    missing = []
    for ax in _axes_of(fig):
        for axis in _axis_objects(ax):
            ticks = _shown_tick_labels(axis)
            label = axis.get_label().get_text()
            words = not any(_numeric(t.get_text()) for t in ticks)  # categories need no unit
            if ticks and not label.strip() or ticks and not words and "]" not in label:
                missing.append(f"{ax.get_title()!r}: {axis.axis_name} reads {label!r}")
    return missing


def _points(ax):
    """The display coordinates of every drawn point of a 2-D axes (lines and scatters)."""
    points = [line.get_transform().transform(line.get_xydata()) for line in ax.lines]
    for collection in ax.collections:
        offsets = collection.get_offsets()
        if len(offsets):
            points.append(collection.get_offset_transform().transform(offsets))
    return np.concatenate(points) if points else np.zeros((0, 2))


def legends_over_data(fig) -> list[str]:
    """Legends that cover data: inside axes over a drawn point, or a figure legend over an
    axes' area."""
    renderer = fig.canvas.get_renderer()
    found = []
    for ax in _axes_of(fig):
        legend = ax.get_legend()
        if legend is not None and ax.name != "3d":
            box = legend.get_window_extent(renderer)
            points = _points(ax)
            points = points[np.all(np.isfinite(points), axis=1)]
            x, y = points.T
            if np.any((box.x0 <= x) & (x <= box.x1) & (box.y0 <= y) & (y <= box.y1)):
                found.append(f"the legend of {ax.get_title()!r} covers data")
    for legend in fig.legends:
        box = legend.get_window_extent(renderer)
        for ax in _axes_of(fig):
            if box.overlaps(ax.get_window_extent(renderer)):
                found.append(f"a figure legend overlaps the axes {ax.get_title()!r}")
    return found


def assert_readable(fig) -> None:
    """Draw `fig` and check the three properties above."""
    drawn(fig)
    assert not overlapping_tick_labels(fig), overlapping_tick_labels(fig)
    assert not unlabelled_axes(fig), unlabelled_axes(fig)
    assert not legends_over_data(fig), legends_over_data(fig)
