"""The post-processing's cheaper forms give what the plain ones give: the line floor's median (without numpy.ma's
import), v_a alone of phase_voltages, and a stage's recorded coordinates read column by column into column-major
arrays (equal to column_stack + Ω t)."""
import dataclasses

import numpy as np
import pytest

from coupling.presets import get_preset
from coupling.spectra import median
from electrical.grid import phase_voltages
from electrical.parameters import VoltageHarmonic


@pytest.mark.parametrize("size", [1, 2, 7, 10, 1001])
def test_median_is_numpys(size):
    x = np.random.default_rng(size).normal(size=size)
    assert median(x) == float(np.median(x))
    x[size // 2] = np.nan
    assert np.isnan(median(x)) and np.isnan(np.median(x))
    assert np.isnan(median(np.array([])))


def test_phase_a_alone_is_the_first_column():
    grid = dataclasses.replace(get_preset("daneshi_far_2012").grid, phase_amplitudes=(1.02, 0.97, 1.0),
                               phase_shifts=(0.01, -0.02, 0.0), harmonics=(VoltageHarmonic(5, 0.03, 0.4),))
    t = np.linspace(0.0, 0.2, 5001)
    full, alone = phase_voltages(grid, t), phase_voltages(grid, t, phases=1)
    assert alone.shape == (t.size, 1) and np.array_equal(alone[:, 0], full[:, 0])
    assert np.abs(full[:, 0]).max() > 100.0


class _Sensors:
    """Stand-in for a solved mbs: each sensor's stored data is [t, value] (planar nodes: [t, x, y, θ])."""

    def __init__(self, data):
        self.data = data
        self.reads = 0
        self.systemData = self

    def GetTime(self):
        return 1.0

    def GetSensorStoredData(self, sensor):
        self.reads += 1
        return self.data[sensor]


def test_recorded_coordinates_are_the_stacked_columns_plus_the_reference_motion():
    from mbs_models.stage_items import PlanetaryStageItems
    rng = np.random.default_rng(2)
    t = np.linspace(0.0, 1.0, 1001)
    data = {k: np.column_stack([t, rng.normal(size=t.size)]) for k in range(10)}
    ref = (160.0, 53.6, -64.0, -64.0, -64.0)
    items = PlanetaryStageItems.__new__(PlanetaryStageItems)
    items.sensor_angles, items.sensor_speeds, items.reference_speeds = (0, 1, 2, 3, 4), (5, 6, 7, 8, 9), ref
    items.extra = {}
    mbs = _Sensors(data)
    tt, q, w = items.coordinates(mbs)
    again = items.coordinates(mbs)  # made once per read of the sensors
    assert again[1] is q and mbs.reads == 10
    plain_q = np.column_stack([data[k][:, -1] for k in range(5)])
    plain_w = np.column_stack([data[k][:, -1] for k in range(5, 10)])
    assert np.array_equal(q, plain_q + np.asarray(ref)[None, :] * t[:, None])
    assert np.array_equal(w, plain_w + np.asarray(ref)[None, :])
    assert np.array_equal(items.extra["_deviations"][0], plain_q) and np.array_equal(tt, t)


def test_find_line_on_the_bins_within_reach_is_the_whole_spectrums():
    """find_line looks only at the bins within its search and floor bands: the same bin, level and floor as the
    same search over the whole spectrum (written out here), for lines inside, near the ends and off the grid."""
    from coupling.spectra import Spectrum, amplitude_spectrum, find_line
    rng = np.random.default_rng(3)
    rate, n = 2000.0, 20000
    t = np.arange(n) / rate
    x = 0.01 * rng.standard_normal(n) + np.sin(2 * np.pi * 123.4 * t) + 0.1 * np.sin(2 * np.pi * 2.3 * t)
    spectrum = amplitude_spectrum(x, rate)
    f, levels = spectrum.frequency, spectrum.level_db
    for predicted in (123.4, 123.47, 2.3, 0.05, 999.9, 500.0):
        got = find_line(spectrum, predicted)
        search = max(0.3, spectrum.resolution)
        near = np.flatnonzero(np.abs(f - predicted) <= search)
        k = near[np.argmax(levels[near])]
        exclude = max(1.0, 2.0 * spectrum.resolution)
        band = (np.abs(f - predicted) <= max(5.0, exclude + 10 * spectrum.resolution)) & (np.abs(f - predicted) > exclude)
        assert got == (float(f[k]), float(levels[k]), float(levels[k] - np.median(levels[band])))
    with pytest.raises(Exception, match="outside the spectrum"):
        find_line(spectrum, 5000.0)
    assert isinstance(spectrum, Spectrum)


def test_provenance_versions_are_importlib_metadatas():
    from importlib.metadata import version

    from coupling.postprocess import _version
    for package in ("numpy", "scipy", "exudyn"):
        assert _version(package) == version(package)
    assert _version("no-such-package-gearsig") == "not installed"
