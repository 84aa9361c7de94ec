"""Amplitude spectra and the line table of a run (plain numpy; docs/model.md section 6).

One normalisation for every spectrum: the mean is removed, a window applied
and the amplitude corrected for the window's coherent gain, so that a
sinusoid of amplitude A shows a peak of A. Levels in dB are relative to a
reference: the rated torque for T_em, the largest line for i_sa.
"""
from __future__ import annotations

import dataclasses
import itertools
import math
from dataclasses import asdict, dataclass

import numpy as np

from typing import Sequence

from mbs_models.kinematics import CharacteristicFrequencies
from mbs_models.validation import ParameterError

from .lines import LineSpec, check_lines, current_sidebands, planetary_stage_lines, torque_lines

WINDOWS = ("hann", "flattop", "rectangular")


@dataclass(frozen=True)
class Spectrum:
    """One-sided amplitude spectrum: ``frequency`` [Hz], ``amplitude`` [signal unit], ``level_db``
    = 20 log10(amplitude / reference)."""

    frequency: np.ndarray
    amplitude: np.ndarray
    reference: float
    window: str

    @property
    def level_db(self) -> np.ndarray:
        with np.errstate(divide="ignore"):
            return 20.0 * np.log10(np.maximum(self.amplitude, 1e-300) / self.reference)

    @property
    def resolution(self) -> float:
        return float(self.frequency[1] - self.frequency[0])


def _window(name: str, n: int) -> np.ndarray:
    if name == "hann":
        return np.hanning(n)
    if name == "flattop":
        k = np.arange(n) * 2.0 * np.pi / (n - 1)
        a = (0.21557895, 0.41663158, 0.277263158, 0.083578947, 0.006947368)
        return a[0] - a[1] * np.cos(k) + a[2] * np.cos(2 * k) - a[3] * np.cos(3 * k) + a[4] * np.cos(4 * k)
    if name == "rectangular":
        return np.ones(n)
    raise ParameterError("window", name, "must be one of " + ", ".join(repr(w) for w in WINDOWS))


def amplitude_spectrum(signal: np.ndarray, sample_rate: float, window: str = "hann",
                       reference: float | None = None) -> Spectrum:
    """Amplitude spectrum of a uniformly sampled ``signal`` at ``sample_rate`` [Hz].

    Mean removed, ``window`` applied, amplitude corrected by the window's coherent gain:
    A_k = 2 |X_k| / Σ w. ``reference`` (default: the largest amplitude) sets 0 dB.
    """
    x = np.asarray(signal, dtype=float)
    if x.ndim != 1 or x.size < 16:
        raise ParameterError("signal", f"{x.size} samples", "needs a 1-D record of at least 16 samples")
    if not np.all(np.isfinite(x)):
        raise ParameterError("signal", "NaN/inf", "the record holds non-finite values")
    w = _window(window, x.size)
    spectrum = np.fft.rfft((x - x.mean()) * w)
    amplitude = 2.0 * np.abs(spectrum) / w.sum()
    frequency = np.fft.rfftfreq(x.size, 1.0 / sample_rate)
    if reference is None:
        reference = float(amplitude.max()) or 1.0
    return Spectrum(frequency=frequency, amplitude=amplitude, reference=float(reference), window=window)


DETECTION_DB = 6.0  # a line less than this far above its local floor is "not detected"
RESOLVE_BINS = 2.0  # two asked-for lines closer than this many bins cannot both be reported


@dataclass(frozen=True)
class Line:
    """One characteristic line of a spectrum, as the line table lists it.

    resolved : False when another asked-for line of the same signal lies closer than
        :data:`RESOLVE_BINS` bins (or was found in the same bin): the record is too short to tell them
        apart, so ``found_hz`` and ``level_db`` may belong to either; lengthen the record
        (resolution = 1/record)
    """

    signal: str  # "torque" or "current"
    name: str  # e.g. "f_m", "fs-f_sg"
    predicted_hz: float
    found_hz: float
    level_db: float
    above_floor_db: float
    resolved: bool = True
    group: str = "stage"  # the element that declared it (coupling.lines.LineSpec.group)

    @property
    def detected(self) -> bool:
        """At least :data:`DETECTION_DB` (6 dB) above the local noise floor."""
        return self.above_floor_db >= DETECTION_DB

    @property
    def floor_db(self) -> float:
        """The local noise floor [dB] the line was measured against."""
        return self.level_db - self.above_floor_db

    def as_dict(self) -> dict:
        return asdict(self)


def median(values) -> float:
    """The median of a 1-D float array, as ``np.median`` (NaN if any is NaN) but without its first call's import
    of numpy.ma (0.04 s of a run's post-processing)."""
    x = np.sort(np.asarray(values, dtype=float).ravel())
    if x.size == 0 or np.isnan(x[-1]):
        return float("nan")
    mid = x.size // 2
    return float(x[mid]) if x.size % 2 else float((x[mid - 1] + x[mid]) / 2.0)


def find_line(spectrum: Spectrum, predicted_hz: float, search_hz: float = 0.3,
              floor_band_hz: float = 5.0, exclude_hz: float = 1.0) -> tuple[float, float, float]:
    """The largest bin within ``predicted ± search_hz`` (at least ± one bin): (found frequency [Hz], level [dB], height above the
    local noise floor [dB]). The floor is the median level in ``predicted ± floor_band_hz`` outside
    ``± exclude_hz`` of the prediction."""
    f = spectrum.frequency
    # a short record has bins wider than the window: look at least one bin either side
    search_hz = max(search_hz, spectrum.resolution)
    # a short record's bins can be wider than the band: keep at least 2 bins excluded and 10 bins of band
    exclude_hz = max(exclude_hz, 2.0 * spectrum.resolution)
    floor_band_hz = max(floor_band_hz, exclude_hz + 10.0 * spectrum.resolution)
    # only the bins within reach (the frequencies ascend): the same bins, levels and floor as over the whole
    # spectrum, without its 20 log10 and two distance passes at every line (0.03 s a run's line table)
    reach = max(search_hz, floor_band_hz)
    lo = max(int(np.searchsorted(f, predicted_hz - reach, side="left")) - 1, 0)
    hi = min(int(np.searchsorted(f, predicted_hz + reach, side="right")) + 1, f.size)
    f, levels = f[lo:hi], Spectrum(f[lo:hi], spectrum.amplitude[lo:hi], spectrum.reference, spectrum.window).level_db
    near = np.flatnonzero(np.abs(f - predicted_hz) <= search_hz)
    if near.size == 0:
        raise ParameterError("predicted_hz", predicted_hz,
                             f"outside the spectrum (0 to {spectrum.frequency[-1]:.1f} Hz) or between bins; "
                             "widen search_hz")
    k = near[np.argmax(levels[near])]
    band = (np.abs(f - predicted_hz) <= floor_band_hz) & (np.abs(f - predicted_hz) > exclude_hz)
    floor = median(levels[band]) if band.any() else float("nan")
    return float(f[k]), float(levels[k]), float(levels[k] - floor)


TORQUE_LINES = ("f_sg", "f_p", "f_m", "2f_m", "3f_m")
CURRENT_LINES = ("fs-f_sg", "fs+f_sg", "fs-f_p", "fs+f_p", "fs-f_m", "fs+f_m")


def torque_line_frequencies(freqs: CharacteristicFrequencies) -> dict[str, float]:
    """Lines of T_em, eq. (24)-(25): f_sg, f_p, and the mesh frequency with its harmonics [Hz]."""
    return torque_lines(planetary_stage_lines(freqs))


def _order_term(order: int, name: str) -> str:
    return ("+" if order > 0 else "-") + (f"{abs(order)}{name}" if abs(order) != 1 else name)


def current_line_frequencies(freqs: CharacteristicFrequencies, supply_hz: float,
                             max_order: int = 1, prefix: str = "") -> dict[str, float]:
    """Stator-current sidebands of eq. (36), f = f_s ± n f_sg ± p f_p ± q f_m [Hz].

    ``max_order`` = 1 gives the six first-order lines (one of n, p, q is ±1); higher values add every
    combination with |n| + |p| + |q| ≤ max_order. Frequencies are given as |f|: a real signal shows a
    negative f at its mirror. ``prefix`` names a stage of a chain in the base names (``fs-s1.f_sg+2s1.f_m``).
    """
    out: dict[str, float] = {}
    for base in ("f_sg", "f_p", "f_m"):
        for sign in (-1, 1):
            # a real signal shows a negative frequency at its mirror: fs − f_m = −547 Hz appears at +547 Hz
            out[f"fs{'+' if sign > 0 else '-'}{prefix}{base}"] = abs(supply_hz + sign * getattr(freqs, base))
    if max_order > 1:
        rng = range(-max_order, max_order + 1)
        for n, p, q in itertools.product(rng, rng, rng):
            total = abs(n) + abs(p) + abs(q)
            if total < 2 or total > max_order:
                continue
            f = abs(supply_hz + n * freqs.f_sg + p * freqs.f_p + q * freqs.f_m)
            if f < 1e-9:
                continue
            name = "fs" + "".join(_order_term(o, prefix + b) for o, b in ((n, "f_sg"), (p, "f_p"), (q, "f_m")) if o)
            out[name] = f
    return out


def mesh_sideband_lines(current: Spectrum, freqs: CharacteristicFrequencies, supply_hz: float,
                        harmonics: Sequence[int] = (2, 3), search_hz: float = 0.3) -> list[Line]:
    """The stator-current lines f_s ± k f_m of eq. (36) (n = p = 0, q = ±k) for the mesh harmonics k in
    ``harmonics``, found as the line table finds its lines (:func:`find_line`): the transmission error
    and the stiffness carry harmonics of f_m, and their sidebands stand as tall as the first-order ones
    (the paper's Fig. 7b). Named as :func:`current_line_frequencies` names them (``fs-2f_m``, ``fs+3f_m``)."""
    wanted = {f"fs{sign}{k}f_m" for k in harmonics for sign in "+-"}
    predictions = {name: f for name, f in current_line_frequencies(freqs, supply_hz, max(harmonics)).items()
                   if name in wanted and f + search_hz < current.frequency[-1]}
    lines = []
    for name, predicted in predictions.items():
        found, level, height = find_line(current, predicted, search_hz)
        lines.append(Line("current", name, float(predicted), found, level, height))
    return lines


def line_table(torque: Spectrum | None, current: Spectrum | None, freqs: CharacteristicFrequencies,
               supply_hz: float, search_hz: float = 0.3, current_order: int = 1,
               extra: Sequence[LineSpec] = ()) -> list[Line]:
    """The line table of a single-stage run: the stage's lines of eq. (25), the eq. (36) sidebands up to
    ``current_order``, and the lines other elements declare (``extra``: faults, the drive), each with its
    first-order sidebands. Each line is the largest bin within ±``search_hz`` of its prediction."""
    specs = planetary_stage_lines(freqs) + list(extra)
    higher = {name: f for name, f in current_line_frequencies(freqs, supply_hz, current_order).items()
              if name not in CURRENT_LINES}
    return lines_from_specs(torque, current, specs, supply_hz, search_hz, higher)


def lines_from_specs(torque: Spectrum | None, current: Spectrum | None, specs: Sequence[LineSpec],
                     supply_hz: float, search_hz: float = 0.3, extra_current: dict[str, float] | None = None
                     ) -> list[Line]:
    """The line table of any drive train from its elements' declared lines (:mod:`coupling.lines`):
    every declared torque line in T_em, the f_s ± f sidebands of those that carry them in i_sa, plus
    ``extra_current`` (name → Hz, e.g. higher orders of eq. (36)). Lines above what the sampling rate
    resolves are left out."""
    if search_hz < 0.3:
        raise ParameterError("search_hz", search_hz, "must be >= 0.3 Hz (docs/model.md section 6: predictions "
                                                     "carry the base-radius mismatch)")
    check_lines(specs)
    groups = {spec.name: spec.group for spec in specs}
    current_predictions = current_sidebands(specs, supply_hz)
    for name, f in (extra_current or {}).items():
        current_predictions.setdefault(name, f)
    lines: list[Line] = []
    for signal, spectrum, predictions in (
            ("torque", torque, torque_lines(specs) if torque is not None else {}),
            ("current", current, current_predictions if current is not None else {})):
        found_lines = []
        for name, predicted in predictions.items():
            if predicted + search_hz >= spectrum.frequency[-1]:
                continue  # above what the sampling rate resolves
            found, level, height = find_line(spectrum, predicted, search_hz)
            group = groups.get(name) or groups.get(name[3:], "stage")
            found_lines.append(Line(signal, name, float(predicted), found, level, height, group=group))
        if found_lines:
            # the supply's fundamental is a line of the current too: a sideband on top of it is not resolved
            others = (supply_hz,) if signal == "current" else ()
            lines.extend(mark_unresolved(found_lines, spectrum.resolution, neighbours_hz=others))
    return lines


def mark_unresolved(lines: list[Line], bin_hz: float, bins: float = RESOLVE_BINS,
                    neighbours_hz: tuple[float, ...] = ()) -> list[Line]:
    """``lines`` (one signal) with ``resolved=False`` on every line whose prediction lies within
    ``bins`` × ``bin_hz`` of another's or of a known line ``neighbours_hz`` [Hz] (the supply, for the
    current), or that was found in the same bin as another: a record of T seconds has bins 1/T apart
    and a window's main lobe is a few bins wide, so such lines cannot both be measured. The table keeps
    them (a caller may still want the number) and says so; the command line warns on stderr."""
    unresolved = set()
    for i, a in enumerate(lines):
        if any(abs(a.predicted_hz - f) < bins * bin_hz for f in neighbours_hz):
            unresolved.add(i)
        for j in range(i + 1, len(lines)):
            b = lines[j]
            if abs(a.predicted_hz - b.predicted_hz) < bins * bin_hz or abs(a.found_hz - b.found_hz) < 0.5 * bin_hz:
                unresolved.update((i, j))
    return [dataclasses.replace(l, resolved=False) if k in unresolved else l for k, l in enumerate(lines)]


# ------------------------------------------------------------------------------ signatures under changing speed
def order_spectrum(signal: np.ndarray, angle: np.ndarray, samples_per_revolution: int | None = None,
                   window: str = "hann", reference: float | None = None) -> Spectrum:
    """Amplitude spectrum of ``signal`` over the rotation ``angle`` [rad] of a shaft (order tracking):
    the signal is resampled at constant angle steps Δθ = 2π/M by linear interpolation and
    :func:`amplitude_spectrum` taken with a "sampling rate" of M samples per revolution, so the returned
    ``frequency`` is in orders of that shaft [cycles per revolution] and a line locked to the shaft's
    angle (the mesh at order Z_r of the carrier) stays one line when the speed wanders. Resolution:
    1/(number of revolutions) orders.

    ``angle`` must increase strictly; M (default) keeps the record's number of samples.
    """
    x = np.asarray(signal, dtype=float)
    theta = np.asarray(angle, dtype=float)
    if theta.shape != x.shape or x.ndim != 1:
        raise ParameterError("angle", f"{theta.shape} samples", f"must match the signal's {x.shape} samples")
    if not np.all(np.diff(theta) > 0.0):
        raise ParameterError("angle", "not increasing", "order tracking needs a shaft turning one way (strictly "
                                                        "increasing angle)")
    revolutions = (theta[-1] - theta[0]) / (2.0 * np.pi)
    if samples_per_revolution is None:
        samples_per_revolution = max(16, int(round(x.size / revolutions)))
    n = int(np.floor(revolutions * samples_per_revolution)) + 1
    grid = theta[0] + np.arange(n) * 2.0 * np.pi / samples_per_revolution
    return amplitude_spectrum(np.interp(grid, theta, x), float(samples_per_revolution), window, reference)


@dataclass(frozen=True)
class Spectrogram:
    """A short-time amplitude spectrum: ``time`` [s] (segment centres), ``frequency`` [Hz], ``amplitude``
    [signal unit] (frequency × time), ``level_db`` = 20 log10(amplitude/reference)."""

    time: np.ndarray
    frequency: np.ndarray
    amplitude: np.ndarray
    reference: float

    @property
    def level_db(self) -> np.ndarray:
        return 20.0 * np.log10(np.maximum(self.amplitude, 1e-300) / self.reference)


def _segments(size: int, sample_rate: float, segment_s: float, overlap: float, name: str
              ) -> tuple[int, int, np.ndarray]:
    """(samples per segment, hop, start indices) of segments of ``segment_s`` [s] overlapping by
    ``overlap`` over a record of ``size`` samples (refused with the option's ``name`` when they do not fit)."""
    n = int(round(segment_s * sample_rate))
    if n < 16 or n > size:
        raise ParameterError(name, f"{segment_s:g} s", f"must hold 16 samples to the whole record "
                                                       f"({size / sample_rate:g} s)")
    if not 0.0 <= overlap < 1.0:
        raise ParameterError("overlap", overlap, "must be in [0, 1)")
    hop = max(1, int(round(n * (1.0 - overlap))))
    return n, hop, np.arange(0, size - n + 1, hop)


def spectrogram(signal: np.ndarray, sample_rate: float, segment_s: float = 0.5, overlap: float = 0.75,
                reference: float | None = None, t0: float = 0.0) -> Spectrogram:
    """Short-time amplitude spectra of ``signal``: Hann segments of ``segment_s`` [s] overlapping by
    ``overlap``, each normalised as :func:`amplitude_spectrum` (mean removed, A_k = 2|X_k|/Σw), so a
    steady sinusoid of amplitude A reads A in every segment. ``reference`` (default: the largest
    amplitude) sets 0 dB; ``t0`` [s] is the time of the first sample."""
    x = np.asarray(signal, dtype=float)
    n, hop, starts = _segments(x.size, sample_rate, segment_s, overlap, "segment_s")
    w = np.hanning(n)
    segments = np.stack([x[s:s + n] - x[s:s + n].mean() for s in starts]) * w
    amplitude = (2.0 * np.abs(np.fft.rfft(segments, axis=1)) / w.sum()).T
    if reference is None:
        reference = float(amplitude.max()) or 1.0
    return Spectrogram(time=t0 + (starts + 0.5 * n) / sample_rate, frequency=np.fft.rfftfreq(n, 1.0 / sample_rate),
                       amplitude=amplitude, reference=float(reference))


def line_tracks(lines, supply_hz: float, time: np.ndarray, input_speed: np.ndarray, at: np.ndarray,
                average_s: float = 0.0) -> tuple[dict[str, np.ndarray], dict[str, np.ndarray]]:
    """The predicted line frequencies [Hz] along a record whose speed varies, at each time of ``at`` [s].

    Every rotation and mesh frequency of a gear train, and a rotor drive's nP, is a fixed multiple of the input
    speed (rigid kinematics), so a line predicted at f̄ for the record's mean input speed ω̄ moves as

        f(t) = f̄ · ω(t)/ω̄          (torque lines)
        f_s ± f(t)                   (their i_sa sidebands, eq. (36), any order: the table's ``fs+2f_m`` too)

    with ω(t) the input speed [rad/s] of ``time`` (averaged over ± average_s/2). ``lines`` are the run's
    :class:`Line` table (its ``predicted_hz`` at the mean speeds); lines of a rotor circuit (a converter's
    sampling) do not follow the gears and are left out. Returns (torque tracks, current tracks), name → array
    over ``at``."""
    time, speed = np.asarray(time, dtype=float), np.asarray(input_speed, dtype=float)
    mean = float(np.mean(speed))
    if not math.isfinite(mean) or mean == 0.0:
        raise ParameterError("input_speed", mean, "the input member must turn (a nonzero mean speed)")
    ratio = []
    for t in np.asarray(at, dtype=float):
        keep = np.abs(time - t) <= 0.5 * average_s if average_s > 0.0 else np.array([int(np.argmin(np.abs(time - t)))])
        ratio.append(float(np.mean(speed[keep])) / mean)
    ratio = np.asarray(ratio)
    gear = [line for line in lines if line.group != "rotor_circuit"]
    base = {line.name: line.predicted_hz for line in gear if line.signal == "torque"}
    torque = {name: f * ratio for name, f in base.items()}
    current = {}
    for line in gear:
        if line.signal != "current" or line.name[:3] not in ("fs-", "fs+") or line.name[3:] not in base:
            continue
        sign = -1.0 if line.name[2] == "-" else 1.0
        current[line.name] = np.abs(supply_hz + sign * base[line.name[3:]] * ratio)
    return torque, current


# ------------------------------------------------------------------------ spectra as a field channel takes them
# (docs/model.md section 13: averaging, the floor around each line, the detection rule)
DEFAULT_FALSE_ALARM = 1e-3  # probability that a line of pure noise is reported detected


@dataclass(frozen=True)
class AveragedSpectrum(Spectrum):
    """An amplitude spectrum averaged over ``averages`` segments (Welch; 1 = one long FFT).

    Each bin's power A_k² of pure noise is distributed as (mean) χ²_ν/ν with ``degrees_of_freedom`` ν
    (2 for one FFT; up to 2K for K averages, fewer when segments overlap); ``noise_bandwidth_hz`` is the
    window's equivalent noise bandwidth ENBW = f_s Σw²/(Σw)² [Hz]: white noise of one-sided density S
    [unit²/Hz] gives E[A_k²] = 2 S ENBW (the peak-amplitude scale of :func:`amplitude_spectrum`).
    """

    averages: int = 1
    degrees_of_freedom: float = 2.0
    noise_bandwidth_hz: float = 0.0


def welch_degrees_of_freedom(window: np.ndarray, hop: int, averages: int) -> float:
    """ν of a Welch average of ``averages`` segments of ``window`` shifted by ``hop`` samples:
    ν = 2K / (1 + 2 Σ_{j=1}^{K−1} (1 − j/K) ρ_j²), ρ_j = Σ w[n] w[n + j·hop] / Σ w² (Welch 1967,
    IEEE Trans. Audio Electroacoust. 15(2), the variance of the averaged periodogram of Gaussian noise)."""
    w = np.asarray(window, dtype=float)
    k = int(averages)
    energy = float(np.sum(w * w))
    total = 0.0
    for j in range(1, k):
        shift = j * hop
        if shift >= w.size:
            break
        rho = float(np.sum(w[:-shift] * w[shift:])) / energy
        total += (1.0 - j / k) * rho * rho
    return 2.0 * k / (1.0 + 2.0 * total)


def averaged_spectrum(signal: np.ndarray, sample_rate: float, segment_s: float | None = None,
                      overlap: float = 0.5, window: str = "hann", reference: float | None = None) -> AveragedSpectrum:
    """The amplitude spectrum of ``signal`` [unit] sampled at ``sample_rate`` [Hz], Welch-averaged.

    ``segment_s`` None: one FFT of the whole record, exactly :func:`amplitude_spectrum` (mean removed,
    ``window``, A_k = 2|X_k|/Σw). Otherwise segments of ``segment_s`` [s] overlapping by ``overlap``
    (a fraction in [0, 1)), each with its own mean removed and windowed; their powers averaged,
    A_k = 2 √(mean_j |X_jk|²) / Σw, so a steady sinusoid of amplitude A still reads A and the noise's
    spread shrinks (ν grows, :func:`welch_degrees_of_freedom`). Resolution 1/segment_s.
    """
    x = np.asarray(signal, dtype=float)
    if segment_s is None:
        single = amplitude_spectrum(x, sample_rate, window, reference)
        w = _window(window, x.size)
        return AveragedSpectrum(single.frequency, single.amplitude, single.reference, window, 1, 2.0,
                                float(sample_rate * np.sum(w * w) / np.sum(w) ** 2))
    n, hop, starts = _segments(x.size, sample_rate, segment_s, overlap, "segment")
    if not np.all(np.isfinite(x)):
        raise ParameterError("signal", "NaN/inf", "the record holds non-finite values")
    w = _window(window, n)
    power = np.zeros(n // 2 + 1)
    for s in starts:  # one segment at a time: a 60 s record at 25.6 kHz stays small in memory
        seg = x[s:s + n]
        power += np.abs(np.fft.rfft((seg - seg.mean()) * w)) ** 2
    k = len(starts)
    amplitude = 2.0 * np.sqrt(power / k) / w.sum()
    if reference is None:
        reference = float(amplitude.max()) or 1.0
    return AveragedSpectrum(np.fft.rfftfreq(n, 1.0 / sample_rate), amplitude, float(reference), window, k,
                            welch_degrees_of_freedom(w, hop, k), float(sample_rate * np.sum(w * w) / np.sum(w) ** 2))


def floor_power(spectrum: AveragedSpectrum, centre_hz: float, declared_hz: Sequence[float], band_hz: float = 5.0,
                exclude_hz: float = 1.0) -> tuple[float, int]:
    """The mean noise power per bin [unit², on the A_k² scale] around ``centre_hz`` and the number of bins
    it comes from: the median of A_k² over ``centre ± band_hz`` leaving out ``± exclude_hz`` of every
    declared line ``declared_hz`` (and of the centre), divided by the median of χ²_ν/ν (a median of noise
    powers is below their mean: ln 2 ≈ −1.6 dB for one FFT), so a white floor reads its mean
    E[A_k²] = 2 S ENBW. Band and exclusion keep at least 10 and 3 bins."""
    from scipy.stats import chi2
    f = spectrum.frequency
    exclude_hz = max(exclude_hz, 3.0 * spectrum.resolution)
    band_hz = max(band_hz, exclude_hz + 10.0 * spectrum.resolution)
    keep = np.abs(f - centre_hz) <= band_hz
    keep[0] = False  # the removed mean
    for line in list(declared_hz) + [centre_hz]:
        keep &= np.abs(f - line) > exclude_hz
    if not keep.any():
        return float("nan"), 0
    nu = spectrum.degrees_of_freedom
    median_ratio = float(chi2.median(nu) / nu)
    return float(np.median(spectrum.amplitude[keep] ** 2) / median_ratio), int(keep.sum())


def detection_threshold_db(degrees_of_freedom: float, false_alarm: float = DEFAULT_FALSE_ALARM,
                           bins: int = 1) -> float:
    """How far above the mean floor [dB] a line's bin must rise to be called detected, for a false-alarm
    probability ``false_alarm`` per line searched over ``bins`` bins: a bin of pure noise has power
    P/P̄ ~ χ²_ν/ν, so the threshold is 10 log10(χ²_ν⁻¹(1 − p)/ν) with the per-bin p = 1 − (1 − P_FA)^(1/bins)
    (the largest of ``bins`` independent bins). One FFT (ν = 2) at P_FA = 1e-3, one bin: 8.4 dB."""
    from scipy.stats import chi2
    if not 0.0 < false_alarm < 1.0:
        raise ParameterError("false_alarm", false_alarm, "must be a probability between 0 and 1 (exclusive)")
    p_bin = 1.0 - (1.0 - false_alarm) ** (1.0 / max(1, int(bins)))
    nu = float(degrees_of_freedom)
    return float(10.0 * np.log10(chi2.isf(p_bin, nu) / nu))


@dataclass(frozen=True)
class MeasuredLine:
    """One line of a measured channel's spectrum under the detection rule (:func:`detected_lines`).

    ``level_db``, ``floor_db`` (the mean noise floor around the line, :func:`floor_power`) and
    ``threshold_db`` (above the floor, :func:`detection_threshold_db`) share the channel's dB reference;
    ``detected`` is True when ``above_floor_db`` >= ``threshold_db`` and the line is resolved.
    """

    channel: str
    signal: str  # "torque" or "current": the family of the run's line table the prediction comes from
    name: str
    predicted_hz: float
    found_hz: float
    level_db: float
    above_floor_db: float
    floor_db: float
    threshold_db: float
    detected: bool
    resolved: bool = True
    group: str = "stage"

    def as_dict(self) -> dict:
        return asdict(self)


def detected_lines(spectrum: AveragedSpectrum, channel: str, declared: Sequence[Line], known_hz: Sequence[float] = (),
                   search_hz: float = 0.3, false_alarm: float = DEFAULT_FALSE_ALARM, band_hz: float = 5.0
                   ) -> list[MeasuredLine]:
    """The line table of one measured channel: each declared line (the run's own :class:`Line` s, their
    ``signal``, ``name``, ``predicted_hz``, ``group``, ``resolved``) found as the largest bin within
    ± ``search_hz`` (at least one bin) of its prediction, its floor the median of the band ± ``band_hz``
    with every declared line and ``known_hz`` (the supply) left out by ± (``search_hz`` + 3 bins), and
    ``detected`` by the χ² rule at ``false_alarm``; a line the run's record or this spectrum's bins cannot
    separate from another or from ``known_hz`` (:func:`mark_unresolved`) is ``resolved`` False and not
    detected. Lines beyond the channel's Nyquist frequency are left out."""
    f = spectrum.frequency
    df = spectrum.resolution
    declared_hz = [l.predicted_hz for l in declared] + list(known_hz)
    exclude = search_hz + 3.0 * df
    out: list[MeasuredLine] = []
    for line in declared:
        if line.predicted_hz + search_hz >= f[-1]:
            continue
        near = np.flatnonzero(np.abs(f - line.predicted_hz) <= max(search_hz, df))
        if near.size == 0:
            continue
        k = near[np.argmax(spectrum.amplitude[near])]
        level = float(20.0 * np.log10(max(spectrum.amplitude[k], 1e-300) / spectrum.reference))
        power, _ = floor_power(spectrum, line.predicted_hz, declared_hz, band_hz, exclude)
        floor = float(10.0 * np.log10(max(power, 1e-300) / spectrum.reference ** 2)) if power == power else math.nan
        threshold = detection_threshold_db(spectrum.degrees_of_freedom, false_alarm, near.size)
        height = level - floor
        out.append(MeasuredLine(channel, line.signal, line.name, float(line.predicted_hz), float(f[k]), level, height,
                                floor, threshold, bool(line.resolved and height >= threshold), line.resolved,
                                line.group))
    # the channel's own bins (a Welch segment is shorter than the run's record) may not separate two lines
    out = mark_unresolved(out, df, neighbours_hz=tuple(known_hz))
    return [dataclasses.replace(l, detected=False) if not l.resolved else l for l in out]


def torque_db_reference(rated_torque: float) -> str:
    """The dB reference of T_em spectra, as every axis, table and report writes it."""
    return f"dB re {rated_torque:g} N·m"


def current_db_reference(supply_hz: float) -> str:
    """The dB reference of i_sa spectra, as every axis, table and report writes it."""
    return f"dB re largest line ({supply_hz:g} Hz fundamental)"
