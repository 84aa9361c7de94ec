"""The step rule: Exudyn's generalized-α frequency response predicted in closed form, the linearised gear train,
and the step each kind of gearbox takes."""
from __future__ import annotations

import math
import os

import numpy as np
import pytest

from mbs_models.step_accuracy import (PREDICTED_ERROR_LIMIT_DB, LinearGearTrain, StepAccuracyWarning, choose_step,
                                      generalized_alpha_factors, linear_gear_train)
from mbs_models.validation import ParameterError

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))


def _exudyn_sdof_amplitude(mass, stiffness, damping, omega, step, radius, duration=0.12):
    """Steady amplitude of x under F = sin(Ω t) integrated by Exudyn's GeneralizedAlpha (least-squares fit of
    the last half)."""
    import exudyn as exu
    from exudyn.itemInterface import (CoordinateSpringDamper, LoadCoordinate, MarkerNodeCoordinate, Node1D,
                                      NodePointGround, ObjectMass1D, SensorNode)
    mbs = exu.SystemContainer().AddSystem()
    node = mbs.AddNode(Node1D(referenceCoordinates=[0.0], initialCoordinates=[0.0], initialVelocities=[0.0]))
    mbs.AddObject(ObjectMass1D(nodeNumber=node, mass=mass))
    ground = mbs.AddNode(NodePointGround())
    m_ground = mbs.AddMarker(MarkerNodeCoordinate(nodeNumber=ground, coordinate=0))
    m_node = mbs.AddMarker(MarkerNodeCoordinate(nodeNumber=node, coordinate=0))
    mbs.AddObject(CoordinateSpringDamper(markerNumbers=[m_ground, m_node], stiffness=stiffness, damping=damping))
    mbs.AddLoad(LoadCoordinate(markerNumber=m_node, load=0.0, loadUserFunction=lambda m, t, load: math.sin(omega * t)))
    sensor = mbs.AddSensor(SensorNode(nodeNumber=node, outputVariableType=exu.OutputVariableType.Coordinates,
                                      storeInternal=True, writeToFile=False))
    mbs.Assemble()
    ss = exu.SimulationSettings()
    ss.timeIntegration.numberOfSteps = int(round(duration / step))
    ss.timeIntegration.endTime = duration
    ss.timeIntegration.generalizedAlpha.spectralRadius = radius
    ss.timeIntegration.verboseMode = 0
    ss.solution.sensors.writePeriod = step
    ss.solution.file.write = False
    exu.SolveDynamic(mbs, ss)
    data = mbs.GetSensorStoredData(sensor)
    keep = data[:, 0] > 0.5 * duration
    t, x = data[keep, 0], data[keep, 1]
    a, b = np.linalg.lstsq(np.c_[np.sin(omega * t), np.cos(omega * t)], x, rcond=None)[0]
    return math.hypot(a, b)


@pytest.mark.parametrize("step, radius", [(4e-5, 0.3), (4e-5, 0.7), (2e-5, 0.3)])
def test_the_closed_form_is_exudyns_generalized_alpha(step, radius):
    """A 3.8 kHz oscillator (2 % damping) forced at 2.07 kHz: Exudyn's steady amplitude against the exact one
    is the closed form's prediction within 1e-4 dB (the GRC gearbox's mode and line)."""
    m, f_n, zeta, f = 1.0, 3800.0, 0.02, 2070.0
    w_n, omega = 2 * math.pi * f_n, 2 * math.pi * f
    k, d = m * w_n ** 2, 2 * zeta * m * w_n
    simulated = _exudyn_sdof_amplitude(m, k, d, omega, step, radius)
    exact = 1.0 / abs(k - omega ** 2 * m + 1j * omega * d)
    s_v, s_a = generalized_alpha_factors(omega, step, radius)
    predicted = 1.0 / abs(k + s_a * m + s_v * d)
    assert 20 * math.log10(simulated / exact) == pytest.approx(20 * math.log10(predicted / exact), abs=1e-4)
    assert abs(20 * math.log10(predicted / exact)) > 0.04  # the effect is there to be predicted


def test_the_factors_tend_to_the_continuous_ones():
    omega = 2 * math.pi * 1000.0
    for h in (1e-5, 1e-6):
        s_v, s_a = generalized_alpha_factors(omega, h, 0.3)
        assert s_v / (1j * omega) == pytest.approx(1.0, abs=(omega * h) ** 2)
        assert s_a / (-omega ** 2) == pytest.approx(1.0, abs=(omega * h) ** 2)


def test_bad_input_is_refused():
    with pytest.raises(ParameterError, match="spectral_radius"):
        generalized_alpha_factors(1.0, 1e-5, 1.2)
    with pytest.raises(ParameterError, match="step"):
        generalized_alpha_factors(1.0, 0.0, 0.3)
    model = LinearGearTrain(np.eye(1), np.zeros((1, 1)), np.eye(1) * (2 * math.pi * 3800.0) ** 2, np.ones(1),
                            (np.ones(1),), (3800.0,))
    with pytest.raises(ParameterError, match="step"):
        choose_step(model, [("3f_m", 2070.0, 0)], -4e-5, 0.3)
    # no divisor reaches a tiny limit: the finest step, said
    with pytest.warns(StepAccuracyWarning, match="predicted error.*3f_m.*3800 Hz"):
        choice = choose_step(model, [("3f_m", 2070.0, 0)], 4e-5, 0.3, limit_db=1e-9)
    assert choice.divisor == 8 and not choice.within_limit and choice.as_dict()["within_limit"] is False


def test_a_single_mode_model_divides_the_step_as_its_closed_form_says():
    """One oscillator: the chosen divisor is the smallest n with |error(h/n)| <= the limit, by direct search."""
    w_n = 2 * math.pi * 3800.0
    model = LinearGearTrain(np.eye(1), np.eye(1) * 2 * 0.02 * w_n, np.eye(1) * w_n ** 2, np.ones(1),
                            (np.ones(1),), (3800.0,))
    omega = 2 * math.pi * 2070.0

    def error(h):
        s_v, s_a = generalized_alpha_factors(omega, h, 0.3)
        return 20 * math.log10(abs((w_n ** 2 - omega ** 2 + 1j * omega * 2 * 0.02 * w_n)
                                   / (w_n ** 2 + s_v * 2 * 0.02 * w_n + s_a)))
    expected = next(n for n in range(1, 9) if abs(error(4e-5 / n)) <= PREDICTED_ERROR_LIMIT_DB)
    choice = choose_step(model, [("line", 2070.0, 0)], 4e-5, 0.3)
    assert choice.divisor == expected > 1
    assert choice.step == pytest.approx(4e-5 / expected)
    assert choice.errors_db["line"] == pytest.approx(error(4e-5 / expected))


def _grc():
    from coupling.config import load_config
    return load_config(os.path.join(ROOT, "examples", "grc_750kw.toml"))


def test_the_linearised_chain_has_the_generator_on_its_shaft_and_the_modes_of_modes():
    """The step rule's linear model is the modes command's: same natural frequencies (the generator behind the
    last shaft included)."""
    from mbs_models.gearbox import chain_modes
    params = _grc()
    model = linear_gear_train(params.gearbox, params.generator.rotor_inertia, 1000.0)
    modes = chain_modes(params.gearbox, generator_inertia=params.generator.rotor_inertia)
    flexible = [f for f in model.natural_frequencies_hz if f > 1.0]
    assert flexible == pytest.approx([f for f in modes.natural_frequencies_hz if f > 1.0], rel=1e-6)
    assert len(model.excitations) == 3
    assert all(np.linalg.norm(e) > 0 for e in model.excitations)


def test_each_gearbox_takes_its_step():
    """The paper's stage (modes at 9.8 and 45 kHz) keeps 4e-5 s; the GRC chain (a 3.8 kHz mode near its 2.07 kHz
    s3.3f_m) takes 2e-5 s, where its measured largest line error is 0.10 dB (0.62 dB at 4e-5 s; README);
    'fixed' and the explicit solver keep the step as given."""
    from coupling.presets import get_preset
    from coupling.protocol import RunProtocol
    from coupling.solver_settings import choose_run_step
    paper = get_preset("daneshi_far_2012")
    protocol, choice = choose_run_step(paper, RunProtocol(), "torsional")
    assert protocol.step == 4e-5 and choice.divisor == 1 and protocol.step_rule == "fixed"
    assert abs(choice.worst_line[1]) < PREDICTED_ERROR_LIMIT_DB
    grc = _grc()
    protocol, choice = choose_run_step(grc, RunProtocol(), "torsional")
    assert choice.divisor == 2 and protocol.step == pytest.approx(2e-5)
    assert choice.largest_step_errors_db["s3.3f_m"] < -PREDICTED_ERROR_LIMIT_DB  # the line that needs it
    assert RunProtocol(**{**vars(protocol)}).decimation == 2  # still a whole number of steps a sample
    for fixed in (RunProtocol(step_rule="fixed"), RunProtocol(solver="rk44", step=4e-5)):
        same, none = choose_run_step(grc, fixed, "torsional")
        assert same is fixed and none is None


def test_the_step_rule_is_checked():
    from coupling.protocol import RunProtocol
    with pytest.raises(ParameterError, match="step_rule"):
        RunProtocol(step_rule="adaptive")


def test_decimated_series_are_right_to_their_last_sample():
    """A step below the sampling period (5 steps a sample here) makes the run low-pass filter and decimate its
    series: a 597 Hz line on a 500 N mean stays right at both ends of the record (the filter's zero padding
    used to pull the last sample 200 N towards 0), and a 20 kHz component above the 12.5 kHz Nyquist frequency
    of the output is removed."""
    from coupling.postprocess import _decimate
    step, d = 8e-6, 5
    t = np.arange(12501) * step
    wanted = 500.0 + 20.0 * np.sin(2 * np.pi * 597.0 * t)
    y = _decimate(wanted + 5.0 * np.sin(2 * np.pi * 20000.0 * t), d)
    assert y.shape == wanted[::d].shape
    assert np.abs(y - wanted[::d]).max() < 0.2  # 0.04 % of the mean, at the ends too
    assert np.abs(y - wanted[::d])[-3:].max() < 0.2 and np.abs(y - wanted[::d])[:3].max() < 0.2
