"""Line labels of a figure's axes (:mod:`coupling.plots`): the marks of the table's lines, their labels in rows
above the traces, each joined to its marker by a leader line and placed so that no label overlaps another or
the axes' frame, measured in the figure renderer's pixels; and the label boxes and leader segments tests
read back."""
from __future__ import annotations

from dataclasses import dataclass
from typing import Sequence

from matplotlib.text import Text

LABEL_GID = "line-label"
LABEL_FONTSIZE = 7
MAX_LABEL_ROWS = 7   # beyond this many rows of labels only the detected lines are labelled


@dataclass
class Mark:
    """A point to mark and label: ``x`` [Hz], ``y`` [dB], its label text and style."""

    x: float
    y: float
    text: str
    color: str = "tab:red"
    marker: str = "v"
    filled: bool = True
    labelled: bool = True
    secondary: bool = False  # a comparison trace's mark: drawn smaller, under the figure's own marks


def draw_marks(ax, marks: Sequence[Mark]) -> None:
    """The markers of ``marks`` (filled or hollow); a comparison trace's (``secondary``) smaller and under
    the others, so a line both traces show keeps the figure's own mark on top."""
    for m in sorted(marks, key=lambda m: not m.secondary):
        ax.plot([m.x], [m.y], m.marker, color=m.color, ms=4 if m.secondary else 5,
                mfc=m.color if m.filled else "none", mew=1.0, zorder=4 if m.secondary else 5)


def place_labels(ax, marks: Sequence[Mark], fontsize: float = LABEL_FONTSIZE, data_top: float | None = None) -> list:
    """The labels of the ``marks`` that are ``labelled``, in rows at the top of ``ax``, with leader lines.

    In pixels measured by the figure's renderer: the labels, in order of frequency, are dealt to R rows in
    turn (label k to row k mod R), their centres kept in the marks' order (so no two leader lines cross)
    and as near their marks as the labels before them in the row allow (pushed right, then back left from
    the frame's edge); R is the smallest number of rows (up to :data:`MAX_LABEL_ROWS`) for which all fit
    inside the frame with no label more than 2.5 label widths from its mark. Where even that many rows do
    not hold them, the longest names (the highest-order combinations) keep their markers and lose their
    labels. The y range is then raised so the traces
    (``data_top`` [dB], default the highest mark) stay below the label rows. Call it after the figure's
    layout is final (no tight_layout afterwards). Returns the label artists (gid :data:`LABEL_GID`).
    """
    fig = ax.figure
    labelled = [m for m in marks if m.labelled]
    if not labelled:
        return []
    renderer = fig.canvas.get_renderer()
    box = ax.get_window_extent(renderer)
    pad, gap, hgap = 4.0, 3.0, 10.0
    sizes = []
    for m in labelled:
        probe = ax.text(0, 0, m.text, fontsize=fontsize)
        extent = probe.get_window_extent(renderer)
        sizes.append((extent.width, extent.height))
        probe.remove()
    height = max(h for _, h in sizes)
    x_left, x_right = box.x0 + pad, box.x1 - pad
    order = sorted(range(len(labelled)), key=lambda k: labelled[k].x)
    wants = {k: ax.transData.transform((labelled[k].x, 0.0))[0] for k in order}
    marks_px = {k: ax.transData.transform((labelled[k].x, labelled[k].y)) for k in order}

    def layout(sequence: list[int], n_rows: int):
        """{label: (row, centre)}: the j-th label of ``sequence`` in row j mod n_rows, the centres
        non-decreasing along the sequence, each label clear of the one before it in its row and as near
        its mark as that allows; None if they do not fit inside the frame."""
        n = len(sequence)
        widths = [sizes[k][0] for k in sequence]
        c = [0.0] * n
        for j, k in enumerate(sequence):  # forward: as near the mark as the labels before allow
            c[j] = min(max(wants[k], x_left + widths[j] / 2), x_right - widths[j] / 2)
            if j:
                c[j] = max(c[j], c[j - 1])
            if j >= n_rows:
                c[j] = max(c[j], c[j - n_rows] + (widths[j - n_rows] + widths[j]) / 2 + hgap)
        for j in range(n - 1, -1, -1):  # backward: back inside the right edge
            c[j] = min(c[j], x_right - widths[j] / 2)
            if j + 1 < n:
                c[j] = min(c[j], c[j + 1])
            if j + n_rows < n:
                c[j] = min(c[j], c[j + n_rows] - (widths[j] + widths[j + n_rows]) / 2 - hgap)
        if any(c[j] - widths[j] / 2 < x_left - 0.5 for j in range(n)):
            return None
        return {k: (j % n_rows, c[j]) for j, k in enumerate(sequence)}

    lo, hi = ax.get_ylim()
    top = max([m.y for m in marks] + ([data_top] if data_top is not None else []))

    def raised_top(n_rows: int) -> float:
        """The top of the y range that keeps the traces below ``n_rows`` rows of labels."""
        free = 1.0 - (pad + n_rows * (height + gap)) / box.height - 0.03
        return lo + (top - lo) / free if free > 0.2 and top > lo else hi

    def first_crossing(placement, n_rows: int):
        """The first pair of labels whose leader lines cross, or None."""
        new_hi = raised_top(n_rows)
        segments = {k: ((centre, box.y1 - pad - (row + 0.5) * (height + gap)),
                        (marks_px[k][0], box.y0 + (labelled[k].y - lo) / (new_hi - lo) * box.height))
                    for k, (row, centre) in placement.items()}
        keys = list(placement)
        for i, a in enumerate(keys):
            for b in keys[i + 1:]:
                if segments_cross(segments[a], segments[b]):
                    return a, b
        return None

    def uncrossed(n_rows: int):
        """A layout in ``n_rows`` rows and its number of remaining crossings: where two leaders cross (marks
        close together at different heights), the two labels swap places in the sequence, until none do."""
        sequence = list(order)
        placement = layout(sequence, n_rows)
        for _ in range(4 * len(sequence) + 10):
            if placement is None:
                return None, 0
            pair = first_crossing(placement, n_rows)
            if pair is None:
                return placement, 0
            i, j = sequence.index(pair[0]), sequence.index(pair[1])
            sequence[i], sequence[j] = sequence[j], sequence[i]
            swapped = layout(sequence, n_rows)
            if swapped is None:
                break
            placement = swapped
        crossing = 0 if placement is None else sum(1 for _ in [first_crossing(placement, n_rows)] if _)
        return placement, crossing

    all_labels = list(order)
    while True:
        best = None
        for n_rows in range(1, MAX_LABEL_ROWS + 1):
            placement, crossing = uncrossed(n_rows)
            if placement is None:
                continue
            spread = max(abs(placement[k][1] - wants[k]) / sizes[k][0] for k in order)
            score = (crossing, spread > 2.5)
            if best is None or score < best[0]:
                best = (score, n_rows, placement)
            if score == (0, False):
                break
        if best is not None or len(order) <= 1:
            break
        # too many for MAX_LABEL_ROWS rows: the longest name (the highest-order combination) keeps its
        # marker but loses its label, until the rest fit
        order.remove(max(order, key=lambda k: (len(labelled[k].text), labelled[k].x)))
    if best is None:  # a single label wider than the frame: centred on its mark
        n_rows, placement = 1, {k: (0, wants[k]) for k in order}
    else:
        _, n_rows, placement = best
    for k in all_labels:
        if k not in order:
            labelled[k].labelled = False
    rows = [0.0] * n_rows
    placed = [(labelled[k], placement[k][0], placement[k][1]) for k in order]
    # raise the top of the y range so that everything drawn stays below the label band
    if raised_top(len(rows)) != hi:
        ax.set_ylim(lo, raised_top(len(rows)))
    artists = []
    for m, row, centre in placed:
        y_px = box.y1 - pad - (row + 0.5) * (height + gap)
        xy_text = ((centre - box.x0) / box.width, (y_px - box.y0) / box.height)
        artists.append(ax.annotate(m.text, (m.x, m.y), xycoords="data", xytext=xy_text, textcoords="axes fraction",
                                   ha="center", va="center", fontsize=fontsize, color=m.color, gid=LABEL_GID,
                                   arrowprops=dict(arrowstyle="-", lw=0.5, color=m.color, alpha=0.7,
                                                   shrinkA=1.0, shrinkB=3.0)))
    return artists


def leader_segments(ax) -> list[tuple[tuple[float, float], tuple[float, float]]]:
    """The leader lines of ``ax``'s line labels in pixels: (label centre, marked point) each (for tests)."""
    ax.figure.canvas.draw()
    out = []
    for t in ax.texts:
        if t.get_gid() != LABEL_GID:
            continue
        start = ax.transAxes.transform(t.xyann)
        end = ax.transData.transform(t.xy)
        out.append(((float(start[0]), float(start[1])), (float(end[0]), float(end[1]))))
    return out


def segments_cross(a, b) -> bool:
    """Whether two segments ((x, y), (x, y)) cross at a point inside both (touching ends do not count)."""
    (x1, y1), (x2, y2) = a
    (x3, y3), (x4, y4) = b
    d = (x2 - x1) * (y4 - y3) - (y2 - y1) * (x4 - x3)
    if abs(d) < 1e-12:
        return False
    t = ((x3 - x1) * (y4 - y3) - (y3 - y1) * (x4 - x3)) / d
    u = ((x3 - x1) * (y2 - y1) - (y3 - y1) * (x2 - x1)) / d
    return 1e-6 < t < 1 - 1e-6 and 1e-6 < u < 1 - 1e-6


def label_boxes(fig) -> dict:
    """The window extents of the line labels of ``fig`` by axes, and each axes' frame (for tests):
    {axes: (frame_bbox, [label_bbox, ...])}. A label's box is its text's (an annotation's own
    get_window_extent includes its leader line)."""
    fig.canvas.draw()
    renderer = fig.canvas.get_renderer()
    return {ax: (ax.get_window_extent(renderer),
                 [Text.get_window_extent(t, renderer) for t in ax.texts if t.get_gid() == LABEL_GID])
            for ax in fig.axes}
