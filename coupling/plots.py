"""Figures made from run results (never inside the simulation code). Agg backend: no window opens.

Conventions of every figure:

- levels in dB with their reference on the axis, in one wording: :func:`torque_db_reference`
  ("dB re 26 N·m") and :func:`current_db_reference` ("dB re largest line (50 Hz fundamental)");
- every line of the table is marked; its label sits in a band above the traces, joined to its marker by a
  leader line, placed so that no label overlaps another or the axes' frame (:func:`place_labels`);
- a line less than 6 dB above its local floor (``Line.detected`` False) is drawn hollow at the floor and
  labelled "not detected", never as data; a line the record cannot separate from a neighbour
  (``Line.resolved`` False) is drawn as a cross and labelled "unresolved";
- the spectrum's -300 dB cap (zero amplitude) is not drawn: the axis starts just below the noise floor;
- legends stand outside the axes, so they cover no trace.

The ``*_figure`` functions return the open figure (for tests and notebooks); the ``plot_*`` functions
write a PNG (atomically) and close it.
"""
from __future__ import annotations

import math
import os
from dataclasses import dataclass
from pathlib import Path
from typing import Mapping, Sequence

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
from matplotlib.lines import Line2D  # noqa: E402

# the line labels' layout (re-exported: measurement_plots and the tests use them through this module)
from .plot_labels import (LABEL_FONTSIZE, LABEL_GID, MAX_LABEL_ROWS, Mark, draw_marks, label_boxes,  # noqa: E402,F401
                          leader_segments, place_labels, segments_cross)
from .results import write_atomically  # noqa: E402
# the dB references live with the spectra: the line tables need them without matplotlib
from .spectra import DETECTION_DB, Line, Spectrum, current_db_reference, torque_db_reference  # noqa: E402,F401

DPI = 120            # figures are laid out and saved at this resolution (label boxes are measured at it)
CAP_DB = -299.0      # levels at or below this are the -300 dB cap of a zero amplitude: not drawn
LOAD_STUDY_SPAN_DB = 80.0  # the load-study axes span at most this much below their top


def _save(fig, path: str | os.PathLike) -> Path:
    def write(tmp: Path):
        fig.savefig(tmp, dpi=DPI, format="png")
    try:
        return write_atomically(path, write)
    finally:
        plt.close(fig)


# ------------------------------------------------------------------------------------------ spectra
@dataclass
class Trace:
    """One spectrum in a figure: the spectrum, its line table, a legend label and a colour."""

    spectrum: Spectrum
    lines: Sequence[Line] = ()
    label: str = ""
    color: str = "tab:blue"
    mark_color: str = "tab:red"
    labelled: bool = True   # label its lines (an overlaid comparison trace only gets markers)


GROUP_COLORS = ("tab:red", "tab:green", "tab:purple", "tab:orange", "tab:brown", "tab:pink", "tab:olive", "tab:cyan")


def group_colors(trace: Trace) -> dict[str, str]:
    """A colour per line group (the stages of a chain: stage_1, stage_2, ...; a fault; the rotor) in order of
    first appearance; lines of a single group keep the trace's mark colour."""
    groups: list[str] = []
    for line in trace.lines:
        if line.group not in groups:
            groups.append(line.group)
    if len(groups) <= 1:
        return {g: trace.mark_color for g in groups}
    return {g: GROUP_COLORS[i % len(GROUP_COLORS)] for i, g in enumerate(groups)}


def _line_marks(trace: Trace, lo_hz: float, hi_hz: float) -> list[Mark]:
    marks = []
    colors = group_colors(trace)
    for line in trace.lines:
        if not lo_hz <= line.predicted_hz <= hi_hz:
            continue
        color = colors.get(line.group, trace.mark_color)
        secondary = not trace.labelled
        if not line.resolved:
            marks.append(Mark(line.found_hz, line.level_db, f"{line.name}: unresolved", color, "x",
                              labelled=trace.labelled, secondary=secondary))
        elif line.detected:
            marks.append(Mark(line.found_hz, line.level_db, f"{line.name} {line.found_hz:.1f} Hz", color,
                              labelled=trace.labelled, secondary=secondary))
        else:  # not detected: hollow, at the floor it was measured against, never at its "level"
            marks.append(Mark(line.predicted_hz, line.floor_db, f"{line.name}: not detected", color,
                              "o", filled=False, labelled=trace.labelled, secondary=secondary))
    return marks


def trace_style(trace: Trace, traces: Sequence[Trace]) -> dict:
    """How a spectrum is drawn among ``traces``: alone, a thin line; overlaid, the labelled trace (the
    figure's subject) wide and light underneath and each comparison trace thin and opaque on top of it,
    so that where the spectra coincide (most of the band) both stay visible: the comparison as a line
    inside the subject's band."""
    if len(traces) == 1:
        return {"lw": 0.6, "color": trace.color, "alpha": 1.0, "zorder": 2}
    if trace.labelled:
        return {"lw": 2.2, "color": trace.color, "alpha": 0.45, "zorder": 2}
    return {"lw": 0.6, "color": trace.color, "alpha": 1.0, "zorder": 3}


def _fundamental_mark(trace: Trace, supply_hz: float) -> Mark | None:
    f, levels = trace.spectrum.frequency, trace.spectrum.level_db
    near = np.flatnonzero(np.abs(f - supply_hz) <= max(0.5, trace.spectrum.resolution))
    if near.size == 0:
        return None
    k = near[np.argmax(levels[near])]
    return Mark(float(f[k]), float(levels[k]), f"fs {f[k]:.1f} Hz", "k", "v", labelled=trace.labelled)


def _draw_panel(ax, traces: Sequence[Trace], lo_hz: float, hi_hz: float, supply_hz: float | None) -> tuple[list, float]:
    """Traces in [lo_hz, hi_hz] without the -300 dB cap; returns (marks, highest level drawn)."""
    all_levels = []
    for trace in traces:
        f = trace.spectrum.frequency
        keep = (f >= lo_hz) & (f <= hi_hz)
        levels = trace.spectrum.level_db[keep].copy()
        levels[levels <= CAP_DB] = np.nan
        ax.plot(f[keep], levels, label=trace.label or None, **trace_style(trace, traces))
        all_levels.append(levels)
    stacked = np.concatenate(all_levels)
    finite = stacked[np.isfinite(stacked)]
    marks: list[Mark] = []
    for trace in traces:
        marks += _line_marks(trace, lo_hz, hi_hz)
        if supply_hz is not None and lo_hz <= supply_hz <= hi_hz:
            mark = _fundamental_mark(trace, supply_hz)
            if mark is not None:
                marks.append(mark)
    ys = [m.y for m in marks if math.isfinite(m.y) and m.y > CAP_DB]
    if finite.size:
        bottom = min(float(np.percentile(finite, 0.5)), min(ys, default=math.inf)) - 5.0
        top = max(float(finite.max()), max(ys, default=-math.inf))
    elif ys:
        bottom, top = min(ys) - 10.0, max(ys)
    else:
        bottom, top = -200.0, 0.0
    ax.set_xlim(lo_hz, hi_hz)
    ax.set_ylim(bottom, top + 0.05 * (top - bottom) + 1e-9)
    ax.grid(alpha=0.3)
    marks = [m for m in marks if m.y > CAP_DB]
    return marks, top


def _legend_handles(traces: Sequence[Trace]) -> list:
    """The traces as drawn (:func:`trace_style`), then each trace's marks in the colour they are drawn in:
    with several traces every entry names its trace, and a trace whose lines are not labelled says so."""
    handles = []
    for t in traces:
        if t.label:
            style = trace_style(t, traces)
            handles.append(Line2D([], [], color=t.color, lw=style["lw"], alpha=style["alpha"], label=t.label))
    for t in traces:
        statuses = {(l.detected, l.resolved) for l in t.lines}
        if not statuses:
            continue
        colors = group_colors(t)
        color = t.mark_color if len(colors) <= 1 else "0.3"
        whose = ""
        if len(traces) > 1:  # on a line of its own: the legend stays narrow beside the axes
            whose = f"\n({t.label or 'trace'}" + ("" if t.labelled else ";\nlabelled in its own figure") + ")"
        if any(d and r for d, r in statuses):
            handles.append(Line2D([], [], ls="", marker="v", color=color, label="line found" + whose))
        if any(not d for d, r in statuses if r):
            handles.append(Line2D([], [], ls="", marker="o", color=color, mfc="none",
                                  label=f"not detected (< {DETECTION_DB:g} dB above\nfloor), at its floor" + whose))
        if any(not r for _, r in statuses):
            handles.append(Line2D([], [], ls="", marker="x", color=color, label="unresolved (record too short)" + whose))
        if len(colors) > 1:  # a chain: which colour is which stage
            handles += [Line2D([], [], ls="", marker="s", color=c, label=f"lines of {g.replace('_', ' ')}")
                        for g, c in colors.items()]
    return handles


def spectrum_figure(traces: Sequence[Trace], title: str, ylabel: str, max_hz: float = 2000.0,
                    zoom_hz: float | None = None, supply_hz: float | None = None):
    """Amplitude spectra in dB up to ``max_hz``, the table's lines marked and labelled; with ``zoom_hz``
    a second panel of 0 to ``zoom_hz`` Hz below (the current's low sidebands and, with ``supply_hz``, the
    fundamental), whose lines the main panel marks but does not label."""
    panels = 2 if zoom_hz else 1
    fig, axes = plt.subplots(panels, 1, figsize=(10, 4.6 * panels), dpi=DPI, squeeze=False)
    axes = axes[:, 0]
    drawn = []
    ranges = [(0.0, max_hz)] + ([(0.0, zoom_hz)] if zoom_hz else [])
    for ax, (lo, hi) in zip(axes, ranges):
        marks, top = _draw_panel(ax, traces, lo, hi, supply_hz if (zoom_hz is None or hi == zoom_hz) else None)
        if zoom_hz and hi == max_hz:
            for m in marks:  # the zoom panel labels these
                m.labelled = m.labelled and m.x > zoom_hz
            ax.axvspan(0.0, zoom_hz, color="0.9", zorder=0)
        ax.set_xlabel("Frequency (Hz)")
        ax.set_ylabel(ylabel)
        drawn.append((ax, marks, top))
    axes[0].set_title(title, fontsize=10)
    if zoom_hz:
        axes[1].set_title(f"0 to {zoom_hz:g} Hz (shaded in the panel above)", fontsize=9)
    axes[0].legend(handles=_legend_handles(traces), loc="upper left", bbox_to_anchor=(1.01, 1.0), fontsize=7,
                   frameon=False)
    fig.tight_layout()
    for ax, marks, top in drawn:
        draw_marks(ax, marks)
        labels = place_labels(ax, marks, data_top=top)
        if _label_rows(ax) > MAX_LABEL_ROWS:  # too many (high current orders): label the detected ones only
            for artist in labels:
                artist.remove()
            for m in marks:
                m.labelled = m.labelled and m.filled and m.marker != "x"
            place_labels(ax, marks, data_top=top)
    return fig


def _label_rows(ax) -> int:
    ys = {round(t.xyann[1], 4) for t in ax.texts if t.get_gid() == LABEL_GID}
    return len(ys)


def plot_spectrum(spectrum: Spectrum, lines: Sequence[Line], path: str | os.PathLike, title: str, ylabel: str,
                  max_hz: float = 2000.0, zoom_hz: float | None = None, supply_hz: float | None = None) -> Path:
    """One spectrum (:func:`spectrum_figure`) written to ``path`` (PNG)."""
    return _save(spectrum_figure([Trace(spectrum, lines)], title, ylabel, max_hz, zoom_hz, supply_hz), path)


def plot_spectra(traces: Sequence[Trace], path: str | os.PathLike, title: str, ylabel: str, max_hz: float = 2000.0,
                 zoom_hz: float | None = None, supply_hz: float | None = None) -> Path:
    """Several spectra overlaid in one axes (:func:`spectrum_figure`) written to ``path`` (PNG)."""
    return _save(spectrum_figure(traces, title, ylabel, max_hz, zoom_hz, supply_hz), path)


# ------------------------------------------------------------------------------------------ time
def time_figure(time: np.ndarray, signals: dict[str, np.ndarray], title: str, ylabel: str, start: float, stop: float):
    """Time series between ``start`` and ``stop`` [s]; the legend outside the axes."""
    fig, ax = plt.subplots(figsize=(10, 4), dpi=DPI)
    keep = (time >= start) & (time <= stop)
    for name, values in signals.items():
        ax.plot(time[keep], values[keep], lw=0.8, label=name)
    ax.set_xlabel("Time (s)")
    ax.set_ylabel(ylabel)
    ax.set_title(title, fontsize=10)
    ax.grid(alpha=0.3)
    ax.legend(loc="upper left", bbox_to_anchor=(1.01, 1.0), fontsize=8, frameon=False)
    fig.tight_layout()
    return fig


def plot_time(time: np.ndarray, signals: dict[str, np.ndarray], path: str | os.PathLike, title: str, ylabel: str,
              start: float, stop: float) -> Path:
    """Time series between ``start`` and ``stop`` [s] (e.g. the paper's Fig. 7a: 1 s to 1.2 s)."""
    return _save(time_figure(time, signals, title, ylabel, start, stop), path)


# ------------------------------------------------------------------------------------------ load study
_TORQUE_MARKERS = {"f_sg": "o", "f_p": "s", "f_m": "^", "2f_m": "D", "3f_m": "P"}
_BASE_COLORS = {"f_sg": "tab:blue", "f_p": "tab:orange", "f_m": "tab:green", "2f_m": "tab:red", "3f_m": "tab:purple"}


def _style(name: str, k: int) -> dict:
    """Line style of a load-study curve: a colour per base frequency; for a stator sideband fs−X solid
    with downward triangles, fs+X dashed with upward triangles, so each ± pair is told apart."""
    if name.startswith("fs"):
        sign = name[2] if len(name) > 2 else "+"
        base = name[3:]
        return {"color": _BASE_COLORS.get(base, f"C{k}"), "ls": "-" if sign == "-" else "--",
                "marker": "v" if sign == "-" else "^"}
    return {"color": _BASE_COLORS.get(name, f"C{k}"), "ls": "-", "marker": _TORQUE_MARKERS.get(name, "o")}


def _get(line, key):
    return getattr(line, key) if isinstance(line, Line) else line[key]


def _shown(line) -> bool:
    """Drawn as data: detected (>= 6 dB above its floor) and resolved."""
    resolved = getattr(line, "resolved", True) if isinstance(line, Line) else line.get("resolved", True)
    above = _get(line, "above_floor_db")
    return math.isfinite(above) and above >= DETECTION_DB and bool(resolved)


def level_axis_range(lines: Mapping[str, Sequence[Mapping | Line | None]]) -> tuple[float, float]:
    """The y range [dB] of a levels-against-parameter figure: from the detected levels (and the floors of
    the undetected ones), at most :data:`LOAD_STUDY_SPAN_DB` below the top, so a line at the numerical
    floor (~-290 dB) does not squeeze the trends."""
    detected = [_get(l, "level_db") for series in lines.values() for l in series if l is not None and _shown(l)]
    floors = [_get(l, "level_db") - _get(l, "above_floor_db") for series in lines.values() for l in series
              if l is not None and not _shown(l) and math.isfinite(_get(l, "above_floor_db"))]
    if not detected:  # nothing to draw as data: the floors the hollow markers stand at
        return (min(floors) - 10.0, max(floors) + 10.0) if floors else (-200.0, 0.0)
    hi = max(detected + floors) + 5.0 if floors else max(detected) + 5.0
    lo = max(min(detected) - 10.0, hi - LOAD_STUDY_SPAN_DB)
    return lo, max(hi, lo + 20.0)


def draw_levels(ax, x: Sequence[float], lines: Mapping[str, Sequence[Mapping | Line | None]],
                ylim: tuple[float, float]) -> tuple[bool, bool]:
    """Each line's level against ``x`` on ``ax`` (the load study's Figs. 8 and 9, a fault's severity sweep).

    A detected and resolved line is a filled marker on its curve; one that is not is a hollow marker at its
    floor (at the axis' lower edge when the floor lies below it), not joined to the curve, never drawn as
    data; a detected level below the axis is an arrow at the lower edge. Hollow markers that would land on
    one another (several lines undetected at the same x, all at the edge) are set side by side, 2.2 % of
    the x span apart. Returns (any hollow marker, any arrow)."""
    x = np.asarray(x, dtype=float)
    lo, hi = ylim
    span_x = float(np.ptp(x)) if x.size > 1 and np.ptp(x) > 0 else 1.0
    hollow: list[tuple[float, float, dict]] = []
    below_any = False
    for k, (name, series) in enumerate(lines.items()):
        style = _style(name, k)
        level = np.array([_get(l, "level_db") if l is not None and _shown(l) else np.nan for l in series])
        low = level < lo
        level[low] = np.nan
        # a ± pair of sidebands often has equal levels: set the pair 0.8 % of the x span apart
        dodge = {"-": -0.008, "+": 0.008}.get(name[2:3], 0.0) * span_x if name.startswith("fs") else 0.0
        ax.plot(x + dodge, level, ms=5, lw=1.0, label=name, **style)
        if low.any():
            below_any = True
            ax.plot((x + dodge)[low], np.full(low.sum(), lo), ls="", marker=r"$\downarrow$", ms=9,
                    color=style["color"], clip_on=False)
        for p, l in zip(x + dodge, series):
            if l is None or _shown(l):
                continue
            floor = _get(l, "level_db") - _get(l, "above_floor_db")
            y = floor if math.isfinite(floor) else lo
            hollow.append((float(p), min(max(y, lo + 0.02 * (hi - lo)), hi), style))
    # hollow markers closer than a marker's size (3 % of the y span at the same x) go side by side
    placed: list[list[tuple[float, float, dict]]] = []
    for point in sorted(hollow, key=lambda h: (round(h[0] / span_x, 3), h[1])):
        group = placed[-1] if placed else None
        if group and abs(point[0] - group[0][0]) < 0.005 * span_x and abs(point[1] - group[-1][1]) < 0.03 * (hi - lo):
            group.append(point)
        else:
            placed.append([point])
    for group in placed:
        for j, (p, y, style) in enumerate(group):
            shift = (j - (len(group) - 1) / 2.0) * 0.022 * span_x
            ax.plot([p + shift], [y], ls="", marker=style["marker"], color=style["color"], mfc="none", ms=6,
                    clip_on=False, gid="not-detected")
    return bool(hollow), below_any


def level_legend_handles(ax, hollow_any: bool, below_any: bool) -> list:
    """The curves' legend entries plus what a hollow marker and an arrow at the lower edge mean."""
    handles, _ = ax.get_legend_handles_labels()
    if hollow_any:
        handles.append(Line2D([], [], ls="", marker="o", color="0.3", mfc="none",
                              label=f"hollow: not detected (< {DETECTION_DB:g} dB\nabove floor) or unresolved,\n"
                                    f"at its floor or the lower edge"))
    if below_any:
        handles.append(Line2D([], [], ls="", marker=r"$\downarrow$", color="0.3", ms=9,
                              label=f"below the axis (more than\n{LOAD_STUDY_SPAN_DB:g} dB under the top; see the CSV)"))
    return handles


def load_study_figure(loads: Sequence[float], lines: Mapping[str, Sequence[Mapping | Line | None]], title: str,
                      ylabel: str, rated_torque: float = 26.0):
    """Line levels [dB] against load (the paper's Figs. 8 and 9). ``lines[name][k]`` is the line at
    ``loads[k]`` (a :class:`Line` or its dict; None when missing), drawn by :func:`draw_levels`."""
    fig, ax = plt.subplots(figsize=(9, 4.8), dpi=DPI)
    percent = 100.0 * np.asarray(loads, dtype=float)
    lo, hi = level_axis_range(lines)
    hollow_any, below_any = draw_levels(ax, percent, lines, (lo, hi))
    ax.set_ylim(lo, hi)
    ax.set_xlabel(f"Load level (% of rated {rated_torque:g} N·m)")
    ax.set_ylabel(ylabel)
    ax.set_title(title, fontsize=10)
    ax.grid(alpha=0.3)
    ax.legend(handles=level_legend_handles(ax, hollow_any, below_any), loc="upper left", bbox_to_anchor=(1.01, 1.0),
              fontsize=8, frameon=False)
    fig.tight_layout()
    return fig


def plot_load_study(loads: Sequence[float], lines: Mapping[str, Sequence[Mapping | Line | None]],
                    path: str | os.PathLike, title: str, ylabel: str, rated_torque: float = 26.0) -> Path:
    """:func:`load_study_figure` written to ``path`` (PNG)."""
    return _save(load_study_figure(loads, lines, title, ylabel, rated_torque), path)


def plot_order_spectrum(spectrum: Spectrum, path: str | os.PathLike, title: str, ylabel: str,
                        marks: dict[str, float] | None = None, max_order: float | None = None,
                        floor_db: float = -300.0, shaft: str = "carrier") -> Path:
    """An order spectrum (:func:`coupling.spectra.order_spectrum`) in dB up to ``max_order``, with the
    orders in ``marks`` (name → order, e.g. the mesh order Z_r) marked and named in the legend; ``shaft``
    names the member whose rotation the orders count."""
    fig, ax = plt.subplots(figsize=(10, 4.5))
    top = max_order if max_order is not None else float(spectrum.frequency[-1])
    keep = spectrum.frequency <= top
    ax.plot(spectrum.frequency[keep], np.maximum(spectrum.level_db[keep], floor_db), lw=0.6, color="tab:blue")
    for k, (name, order) in enumerate(sorted((marks or {}).items(), key=lambda item: item[1])):
        if order <= top:
            ax.axvline(order, color=f"C{(k + 1) % 10}", lw=0.8, ls="--", label=f"{name} (order {order:.5g})")
    ax.set_xlim(0, top)
    ax.set_xlabel(f"Order of the {shaft} rotation (cycles per revolution)")
    ax.set_ylabel(ylabel)
    ax.set_title(title)
    ax.grid(alpha=0.3)
    if marks:
        ax.legend(loc="upper right", fontsize=8)
    fig.tight_layout()
    return _save(fig, path)


@dataclass
class SpectrogramPanel:
    """One panel of :func:`spectrogram_figure`: a spectrogram (:class:`coupling.spectra.Spectrogram`), its
    predicted line tracks (name → Hz over ``track_time`` [s]), the colour bar's label and the band shown."""

    label: str
    spectrogram: object
    tracks: dict
    bar_label: str
    band_hz: tuple[float, float] = (0.0, 700.0)
    track_time: np.ndarray | None = None  # default: the figure's track_time


TRACK_COLOURS = ("red", "white", "darkorange", "magenta", "cyan", "black", "deeppink", "lime")  # visible on viridis


def spectrogram_figure(panels: Sequence, track_time: np.ndarray, title: str, max_hz: float = 700.0,
                       dynamic_db: float | None = None):
    """Spectrograms one above the other, each with its predicted line tracks drawn over it (dashed, named in
    a legend beside the panel, never on the image). ``panels``: :class:`SpectrogramPanel` or (label,
    spectrogram, tracks, colour-bar label) tuples (band 0 to ``max_hz``). A track keeps one colour in every
    panel. ``dynamic_db``: the colour scale's range below the largest level [dB]; None: down to the 5th
    percentile of the levels in the band (the noise floor), so that weak lines stay visible."""
    panels = [p if isinstance(p, SpectrogramPanel) else SpectrogramPanel(*p, band_hz=(0.0, max_hz)) for p in panels]
    fig, axes = plt.subplots(len(panels), 1, figsize=(11, 3.8 * len(panels)), dpi=DPI, squeeze=False)
    colours: dict[str, str] = {}
    for ax, panel in zip(axes[:, 0], panels):
        spec, (lo_hz, hi_hz) = panel.spectrogram, panel.band_hz
        times = panel.track_time if panel.track_time is not None else track_time
        keep = (spec.frequency >= lo_hz) & (spec.frequency <= hi_hz)
        level = spec.level_db[keep]
        top = float(np.max(level))
        bottom = top - dynamic_db if dynamic_db is not None else float(np.percentile(level, 5.0))
        mesh = ax.pcolormesh(spec.time, spec.frequency[keep], level, shading="nearest", cmap="viridis",
                             vmin=bottom, vmax=top)
        bar = fig.colorbar(mesh, ax=ax, pad=0.01)
        bar.set_label(panel.bar_label)
        shown = [(name, f) for name, f in panel.tracks.items() if lo_hz <= np.nanmin(f) and np.nanmax(f) <= hi_hz]
        for name, f in shown:
            colour = colours.setdefault(name, TRACK_COLOURS[len(colours) % len(TRACK_COLOURS)])
            ax.plot(times, f, color=colour, lw=0.8, ls=(0, (4, 3)), alpha=0.9, label=name, gid="track")
        ax.set_ylim(lo_hz, hi_hz)
        ax.set_xlabel("Time (s)")
        ax.set_ylabel("Frequency (Hz)")
        ax.set_title(panel.label, fontsize=10)
        if shown:
            # a grey legend box: the track colours are chosen for the image, white among them
            ax.legend(loc="upper left", bbox_to_anchor=(1.12, 1.0), fontsize=7, title="predicted", title_fontsize=7,
                      facecolor="0.55", framealpha=1.0)
    fig.suptitle(title)
    fig.tight_layout(rect=(0.0, 0.0, 1.0, 0.985))  # the title above the first panel's, not on it
    return fig


def plot_spectrogram(panels: Sequence, track_time: np.ndarray, path: str | os.PathLike, title: str,
                     max_hz: float = 700.0, dynamic_db: float | None = None) -> Path:
    """:func:`spectrogram_figure` written to ``path`` (PNG)."""
    return _save(spectrogram_figure(panels, track_time, title, max_hz, dynamic_db), path)
