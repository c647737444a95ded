"""What a readable figure is, checked on the drawn figure: every axis labelled (with a unit in
brackets where it has ticks), no two tick labels overlapping, and no legend over data (a legend
inside axes holds none of their points; a figure legend lies outside every axes)."""

import itertools

import numpy as np
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.ticker import FixedFormatter


def drawn(fig):
    FigureCanvasAgg(fig).draw()
    return fig


def _axes_of(fig):
    return [ax for ax in fig.axes if ax.get_visible()]


def _axis_objects(ax):
    return [ax.xaxis, ax.yaxis] + ([ax.zaxis] if ax.name == "3d" else [])


def _tick_boxes(fig):
    renderer = fig.canvas.get_renderer()
    boxes = []
    for ax in _axes_of(fig):
        for axis in _axis_objects(ax):
            labels = axis.get_ticklabels(minor=False) + axis.get_ticklabels(minor=True)
            for label in labels:
                if label.get_visible() and label.get_text().strip():
                    boxes.append((label.get_text(), label.get_window_extent(renderer)))
    return boxes


def overlapping_tick_labels(fig) -> list[tuple[str, str]]:
    """The pairs of tick labels (anywhere in the figure) whose boxes intersect."""
    return [
        (a, b)
        for (a, box_a), (b, box_b) in itertools.combinations(_tick_boxes(fig), 2)
        if box_a.overlaps(box_b) and box_a.width > 0 and box_b.width > 0
    ]


def unlabelled_axes(fig) -> list[str]:
    """The axes (by title) with ticks but no label, or numeric ticks and no unit in brackets."""
    missing = []
    for ax in _axes_of(fig):
        for axis in _axis_objects(ax):
            ticks = [t for t in axis.get_ticklabels() if t.get_text().strip()]
            label = axis.get_label().get_text()
            words = isinstance(axis.get_major_formatter(), FixedFormatter)  # categories: no unit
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
            if np.any(box.contains(*points.T)):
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
