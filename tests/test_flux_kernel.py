"""The flux form (mbs_models.kernels.flux_form_source): the meshes, T_em and the machine's flux equations in one
generated kernel. Its forces equal the readable functions (the stage's mesh kernel, electrical.machine's
MachineKernel.torque and flux_derivative with the grid's voltage and a rotor voltage), and its Jacobian equals
central differences of those forces (the analytic ∂T/∂θ, ∂T/∂ψ, ∂(R i)/∂θ and A included)."""
import math
import random

import numpy as np
import pytest

from coupling.presets import get_preset
from electrical.grid import voltage_function
from electrical.machine import MachineKernel
from electrical.machine_kernel import MachineSource
from mbs_models import kernels as K
from mbs_models.kernel_cache import load_source
from mbs_models.kinematics import resolve_mesh_law

PAPER = get_preset("daneshi_far_2012")


def _setup(fidelity, own_rotor=False, ring=False):
    gen, grid = PAPER.generator, PAPER.grid
    law = resolve_mesh_law(PAPER.gearbox, gen.rotor_inertia, waveform="smoothed")
    reference = (160.0, 53.6, -64.0, 0.0) if fidelity == "torsional" else (0.0,) * 4
    desc = law.description(reference, ring, fidelity)
    if fidelity == "planar":
        desc["ring_body"] = ring
    machine = MachineSource(gen, grid, theta_ref=0.4, omega_ref=reference[0])
    desc["sun_torque"] = machine.description()
    source, arity = K.flux_form_source(desc, own_rotor)
    functions, _ = load_source(source, arity, "python")
    layout = K.flux_form_layout(desc, own_rotor)
    runtime = tuple(K.runtime_arguments(desc).values())
    plain = desc.copy()
    plain.pop("sun_torque")
    mesh = K.compile_kernels(plain, "python")
    return desc, functions, layout, runtime, mesh, MachineKernel(gen), voltage_function(grid), reference


def _state(layout, fidelity, seed=1):
    rng = random.Random(seed)
    size, f = layout["size"], layout["fluxes"]
    q = [rng.uniform(-1e-5, 1e-5) for _ in range(size)]
    v = [rng.uniform(-1e-3, 1e-3) for _ in range(size)]
    if fidelity == "planar":  # the carrier turned by 0.3 rad, sun and planets with it in rigid mesh
        rbs, rbp, rbr = (PAPER.gearbox.sun.base_radius, PAPER.gearbox.planet.base_radius,
                         PAPER.gearbox.ring.base_radius)
        c = 0.3
        planet = c - rbr * c / rbp
        q[5] += c
        q[2] += c - rbp * (planet - c) / rbs
        for j in range(8, layout["stage_size"], 3):
            q[j] += planet
    q[layout["rotor"]] += 0.7
    psi = [1.2, -0.5, -0.7, 0.9, -0.2, -0.6]
    for k in range(6):
        q[f + k] = rng.uniform(-1.0, 1.0)  # the flux integrals enter nothing
        v[f + k] = psi[k] * (1.0 + 0.1 * rng.uniform(-1, 1))
    return q, v


@pytest.mark.parametrize("fidelity,own_rotor", [("torsional", False), ("torsional", True), ("planar", False)])
def test_flux_form_equals_the_readable_functions(fidelity, own_rotor):
    desc, fn, layout, runtime, mesh, machine, voltage, reference = _setup(fidelity, own_rotor)
    q, v = _state(layout, fidelity)
    vr = np.array([3.0, -1.0, -2.0])
    t = 0.0123
    out = fn["force"](t, *q, *v, *runtime, vr)
    m, r, f = layout["stage_size"], layout["rotor"], layout["fluxes"]
    meshes = mesh.evaluate_force(t, q[:m], v[:m])
    p = PAPER.generator.pole_pairs
    theta = 0.4 + p * q[r] + p * reference[0] * t
    psi = v[f:f + 6]
    expected = list(meshes) + [0.0] * (layout["size"] - m)
    expected[r] += machine.torque(theta, *psi)
    rates = machine.flux_derivative(theta, *voltage(t), *psi)
    i_r = machine.currents(theta, *psi)[3:]
    expected[f:f + 6] = list(rates[:3]) + [vr[k] - machine.rr * i_r[k] for k in range(3)]
    assert np.allclose(out, expected, rtol=1e-12, atol=1e-9 * max(map(abs, expected)))
    # a zero rotor voltage is the short-circuited rotor of MachineKernel.flux_derivative, to rounding
    shorted = fn["force"](t, *q, *v, *runtime, np.zeros(3))
    assert np.allclose(shorted[f:], rates, rtol=1e-13, atol=1e-12)


@pytest.mark.parametrize("fidelity,own_rotor", [("torsional", False), ("torsional", True), ("planar", False)])
def test_flux_form_jacobian_equals_differences(fidelity, own_rotor):
    desc, fn, layout, runtime, mesh, machine, voltage, reference = _setup(fidelity, own_rotor)
    q, v = _state(layout, fidelity, seed=2)
    vr = np.array([0.5, 0.2, -0.7])
    size, t = layout["size"], 0.0071
    f_ode2, f_ode2_t = 0.37, 1.9
    jac = np.zeros((size, size))
    fn["jacobian"](t, *q, *v, f_ode2, f_ode2_t, *runtime, vr, jac)

    def force(qq, vv):
        return np.array(fn["force"](t, *qq, *vv, *runtime, vr))
    numeric = np.zeros((size, size))
    for j in range(size):
        for kind, factor in ((0, f_ode2), (1, f_ode2_t)):
            step = 1e-9 if kind == 0 else 1e-7
            if kind == 1 and j >= layout["fluxes"]:
                step = 1e-6
            plus, minus = [list(q), list(v)], [list(q), list(v)]
            plus[kind][j] += step
            minus[kind][j] -= step
            numeric[:, j] -= factor * (force(*plus) - force(*minus)) / (2 * step)
    # the analytic mesh part leaves out dk/dφ·δ, the TE and the planar geometric term (docs/model.md 12):
    # compare the machine's rows and columns exactly, the meshes' block to its own approximation
    r, f = layout["rotor"], layout["fluxes"]
    machine_rows = [r] + list(range(f, size))
    for a in machine_rows:
        for b in machine_rows:
            scale = max(abs(numeric[a, b]), 1e-6 * np.abs(numeric[a]).max(), 1e-12)
            assert abs(jac[a, b] - numeric[a, b]) <= 1e-5 * scale + (2e-3 * abs(numeric[a, b]) if (a, b) == (r, r) else 0.0), (a, b)
    m = layout["stage_size"]
    block = numeric[:m, :m].copy()
    mine = jac[:m, :m].copy()
    assert np.abs(mine - block).max() <= 0.05 * np.abs(block).max()


@pytest.mark.parametrize("fidelity", ["torsional", "planar"])
@pytest.mark.parametrize("faulty", [False, True])
def test_parallel_kernels_equal_the_readable_pair(fidelity, faulty):
    """The parallel pair's generated kernels (mbs_models.kernels.parallel_source) against the readable user
    function of mbs_models.parallel, with the pair's TE, a cracked pinion tooth's stiffness pulse and a TE
    pulse; the Jacobian against central differences (its k g gᵀ part)."""
    from coupling.config import load_config
    from mbs_models.mesh_law import PulseShape, StiffnessPulse, TransmissionErrorPulse
    from mbs_models.parallel import resolve_parallel_law
    from mbs_models.parallel_builder import _force_function
    import pathlib
    stage = load_config(pathlib.Path(__file__).parent.parent / "examples" / "grc_750kw.toml").gearbox.stages[1]
    law = resolve_parallel_law(stage)
    if faulty:
        k = law.mean_stiffness
        law = law.with_modifiers(StiffnessPulse(float(law.teeth_pinion), 3.0, 1.4, PulseShape(height=0.3 * k, edge=0.05)),
                                 TransmissionErrorPulse(float(law.teeth_pinion), 5.0, 1.2, PulseShape(height=2e-6, edge=0.1)))
    ref = (0.0, 0.0) if fidelity == "planar" else (12.0, 12.0 * law.rb_1 / law.rb_2)
    desc = dict(law.description(), fidelity=fidelity, reference_speeds=list(ref))
    kern = K.compile_parallel(desc, "python")
    readable = _force_function(law, fidelity == "planar", ref)
    rng = random.Random(5)
    size = kern.size
    for trial in range(20):
        q = [rng.uniform(-2e-6, 2e-6) for _ in range(size)]
        v = [rng.uniform(-1e-3, 1e-3) for _ in range(size)]
        t = rng.uniform(0.0, 2.0)
        if fidelity == "planar":
            q[2] = rng.uniform(-3, 3)
            q[5] = q[2] * law.rb_1 / law.rb_2 + rng.uniform(-1e-5, 1e-5)
        got = kern.force(t, *q, *v, *kern.arguments)
        want = readable(None, t, 0, q, v)
        assert np.allclose(got, want, rtol=1e-10, atol=1e-6 * max(1.0, max(map(abs, want))))
    jac = np.zeros((size, size))
    kern.jacobian(t, *q, *v, 1.0, 0.0, *kern.arguments, jac)
    numeric = np.zeros((size, size))
    for j in range(size):
        plus, minus = list(q), list(q)
        plus[j] += 1e-10
        minus[j] -= 1e-10
        numeric[:, j] = -(np.array(kern.force(t, *plus, *v, *kern.arguments))
                          - np.array(kern.force(t, *minus, *v, *kern.arguments))) / 2e-10
    assert np.abs(jac - numeric).max() <= 0.02 * np.abs(numeric).max()


@pytest.mark.parametrize("fidelity", ["torsional", "planar"])
def test_parallel_stage_on_kernels_moves_as_the_readable_one(fidelity):
    """A GRC parallel stage driven by a torque, built with the readable user functions and with the generated
    kernels (analytic Jacobian): the same motion to the solver's tolerance."""
    import pathlib

    import exudyn as exu
    from exudyn.itemInterface import LoadCoordinate

    from coupling.config import load_config
    from mbs_models.parallel_builder import add_parallel_stage
    from mbs_models.stage import default_simulation_settings
    stage = load_config(pathlib.Path(__file__).parent.parent / "examples" / "grc_750kw.toml").gearbox.stages[1]
    out = []
    for kernels in (None, "python"):
        mbs = exu.SystemContainer().AddSystem()
        items = add_parallel_stage(mbs, stage, fidelity=fidelity, input_speed=2.0, input_torque=2e4,
                                   reference_motion=fidelity == "torsional", analytic_jacobian=True if kernels else
                                   fidelity == "torsional", kernels=kernels)
        assert (items.extra["kernels"] is None) == (kernels is None)
        mbs.AddLoad(LoadCoordinate(markerNumber=items.marker_input, load=2e4))
        mbs.AddLoad(LoadCoordinate(markerNumber=items.marker_output, load=-2e4 * stage_ratio(items)))
        mbs.Assemble()
        ss = default_simulation_settings(2e-5, 0.01, absolute_tolerance=1e-6)
        ss.timeIntegration.newton.modifiedNewtonJacUpdatePerStep = True
        exu.SolveDynamic(mbs, ss, showHints=False)
        out.append(np.array(mbs.systemData.GetODE2Coordinates()))
    assert np.allclose(out[0], out[1], rtol=1e-6, atol=1e-9)


def stage_ratio(items):
    return items.law.rb_2 / items.law.rb_1


def _machine_alone_run(form, load, state=None, radius=None, modified_newton=False, relative_tolerance=None):
    """A Node1D rotor started at the steady state of 0.8 of rated torque, driven by ``load`` times it, on the
    machine alone (``form`` 'user_function', or 'kernel' on its own connector, with ``state`` a flux state),
    1250 steps over 50 ms: (speed [rad/s], ψ [Wb]) at the end."""
    import exudyn as exu
    from exudyn.itemInterface import LoadCoordinate, MarkerNodeCoordinate, Node1D, ObjectRotationalMass1D

    from coupling.generator import add_generator, add_machine_connector, initialize_flux_rates
    from electrical.steady_state import initial_fluxes, speed_for_torque
    gen, grid = PAPER.generator, PAPER.grid
    start = speed_for_torque(gen, grid, -0.8 * gen.rated_torque)
    mbs = exu.SystemContainer().AddSystem()
    node = mbs.AddNode(Node1D(referenceCoordinates=[0.0], initialCoordinates=[0.0], initialVelocities=[start.speed]))
    mbs.AddObject(ObjectRotationalMass1D(nodeNumber=node, inertia=gen.rotor_inertia))
    marker = mbs.AddMarker(MarkerNodeCoordinate(nodeNumber=node, coordinate=0))
    mbs.AddLoad(LoadCoordinate(markerNumber=marker, load=load * gen.rated_torque))
    items = add_generator(mbs, gen, grid, int(node), 0, initial_fluxes=initial_fluxes(gen, grid, start),
                          sensors=False, flux_equations=form, flux_state=state)
    if form == "kernel":
        add_machine_connector(mbs, items, "python")
    mbs.Assemble()
    initialize_flux_rates(mbs, items)
    ss = exu.SimulationSettings()
    ss.timeIntegration.numberOfSteps, ss.timeIntegration.endTime = 1250, 0.05
    ss.timeIntegration.verboseMode = 0
    if radius is not None:
        ss.timeIntegration.generalizedAlpha.spectralRadius = radius
    if relative_tolerance is not None:
        ss.timeIntegration.newton.relativeTolerance = relative_tolerance
    ss.solution.file.write = False
    ss.timeIntegration.newton.useModifiedNewton = modified_newton
    exu.SolveDynamic(mbs, ss, showHints=False)
    speed = float(mbs.GetNodeOutput(node, exu.OutputVariableType.Coordinates_t))
    return speed, np.array(mbs.GetNodeOutput(items.flux_node, items.flux_output))


def test_machine_alone_connector_runs_as_the_separate_generator():
    """The machine's own connector (coupling.generator.add_machine_connector: T_em and eq. (6) on a Node1D
    rotor, analytic Jacobian) against the readable user-function form on a rotor driven at a constant torque:
    the same speed and fluxes after 50 ms."""
    out = [_machine_alone_run(form, 0.8, modified_newton=form == "user_function")
           for form in ("user_function", "kernel")]
    assert out[1][0] == pytest.approx(out[0][0], rel=1e-6)
    assert np.allclose(out[1][1], out[0][1], rtol=0, atol=2e-4 * np.abs(out[0][1]).max())


def _paper_run(form, settle, record, **extra):
    from coupling.protocol import RunProtocol
    from coupling.run import run_drivetrain
    return run_drivetrain(PAPER, RunProtocol(settle_time=settle, record_time=record, resolution=1.0 / record,
                                             flux_equations=form, **extra))


def test_kernel_form_run_equals_the_separate_form():
    """A whole run with the fluxes in the kernel (no pre-step, the watchdog in the force function, ψ from the
    ODE2 node's velocities) against the default's: the same torque and current to the integration error."""
    kernel = _paper_run("kernel", 0.02, 0.1)
    separate = _paper_run("separate", 0.02, 0.1)
    stats = kernel.metadata["solver_statistics"]
    assert stats["newton_iterations"] == stats["steps"]  # one Newton iteration a step
    for name, scale in (("T_em", 26.0), ("i_sa", np.abs(separate.series["i_sa"]).max())):
        assert np.abs(kernel.series[name] - separate.series[name]).max() < 2e-3 * scale, name
    assert kernel.metadata["mean_torque_Nm"] == pytest.approx(separate.metadata["mean_torque_Nm"], rel=1e-4)


@pytest.mark.slow
def test_kernel_form_line_table_within_its_stated_error():
    """The full case (1 s + 10 s): the kernel form's line table (ψ by the trapezoidal rule) within 0.05 dB of
    the separate form's (the study: 0.012 dB at full load; both 0.18 dB from h = 1e-5 s)."""
    kernel = _paper_run("kernel", 1.0, 10.0)
    separate = _paper_run("separate", 1.0, 10.0)
    levels = {(l.signal, l.name): l.level_db for l in separate.lines}
    worst = max(abs(l.level_db - levels[(l.signal, l.name)]) for l in kernel.lines if (l.signal, l.name) in levels)
    assert worst < 0.05


def test_auto_takes_the_kernel_form_where_it_is_proven():
    """'auto' takes the kernel form (ψ by the trapezoidal rule) on both fidelities at the default step and finer
    ones (the study: as close to h = 1e-5 s as the separate form, within 0.012 dB of its line table); an
    explicit choice, the reference profile and the explicit solver are not overridden."""
    from coupling.protocol import RunProtocol
    from coupling.solver_settings import AUTO_KERNEL_FIDELITIES, flux_form_chosen
    assert set(AUTO_KERNEL_FIDELITIES) == {"torsional", "planar"}
    for fidelity in ("torsional", "planar"):
        for step, rate in ((4e-5, 25000.0), (2e-5, 25000.0), (1.0 / 50000.0, 50000.0), (1e-5, 25000.0)):
            assert flux_form_chosen(RunProtocol(step=step, sample_rate=rate), fidelity)
            assert not flux_form_chosen(RunProtocol(step=step, sample_rate=rate, flux_equations="separate"), fidelity)
            assert not flux_form_chosen(RunProtocol(step=step, sample_rate=rate, solver_profile="reference"), fidelity)
            assert not flux_form_chosen(RunProtocol(step=step, sample_rate=rate, solver="rk44"), fidelity)
        assert flux_form_chosen(RunProtocol(flux_equations="kernel"), fidelity)


def test_auto_runs_the_kernel_form_at_the_equivalent_circuits_steady_state():
    """A run with 'auto' (here at 2e-5 s) carries the fluxes in the kernel (one Newton iteration a step) and holds the
    steady state of the equivalent circuit (electrical.steady_state.speed_for_torque at the rated load: the
    generator's mean T_em balances the drive, at the circuit's slip), as the separate form at the same step
    does; their torque and current agree to the integration error."""
    from electrical.steady_state import speed_for_torque
    gen, grid = PAPER.generator, PAPER.grid
    auto = _paper_run("auto", 0.02, 0.1, step=2e-5)
    separate = _paper_run("separate", 0.02, 0.1, step=2e-5)
    stats = auto.metadata["solver_statistics"]
    assert stats["flux_equations"] == "kernel" and separate.metadata["solver_statistics"]["flux_equations"] == "matrix"
    assert stats["newton_iterations"] == stats["steps"]
    circuit = speed_for_torque(gen, grid, gen.rated_torque)
    for run in (auto, separate):
        assert run.metadata["mean_torque_Nm"] == pytest.approx(-gen.rated_torque, rel=1e-4)
        sun_rpm = run.metadata["mean_speed_rpm"]["sun"]
        assert sun_rpm == pytest.approx(circuit.speed * 60.0 / (2.0 * math.pi), rel=1e-6)
    for name, scale in (("T_em", 26.0), ("i_sa", np.abs(separate.series["i_sa"]).max())):
        assert np.abs(auto.series[name] - separate.series[name]).max() < 2e-3 * scale, name


@pytest.mark.parametrize("radius", [0.0, 0.3, 0.7])
def test_trapezoidal_flux_state_integrates_the_fluxes_as_the_ode1_block(radius):
    """With a flux state (mbs_models.flux_trapezoid) the kernel form's fluxes, the velocities of an ODE2 node under
    a damped generalized-α, follow the trapezoidal rule that Exudyn applies to the separate form's ODE1 block: a
    rotor on the machine's own connector through a load step (0.8 to 1 of rated torque, 50 ms) moves as the
    readable ODE1 form to rounding (relative 1e-10), while without the state ψ takes the integrator's damping
    and differs by the integration error (relative 1e-6 or more, except at ρ∞ 1, not tried)."""
    from mbs_models.flux_trapezoid import new_state

    def run(form, state):
        return _machine_alone_run(form, 1.0, new_state(radius) if state else None, radius,
                                  relative_tolerance=1e-10)

    speed, psi = run("user_function", False)
    for state, within in ((True, 1e-10), (False, None)):
        speed_k, psi_k = run("kernel", state)
        error = np.abs(psi_k - psi).max() / np.abs(psi).max()
        if within is None:
            assert error > 1e-6
        else:
            assert error < within and abs(speed_k - speed) < within * speed


def test_trapezoidal_flux_rows_follow_their_recursion():
    """The generated flux rows with a state (python backend), called as Exudyn calls them (at the start time,
    then twice a step, the last call at the accepted state), against the recursion of mbs_models.flux_trapezoid
    written out here: g = f at the start, then g₁ = c (f₁ + f₀) + p_a a₀ + p_g g₀ with
    a₁ = ((f₀ + f₁)/2 − (1 − γ) a₀)/γ after each step, and the Jacobian's flux rows c times the rates'."""
    from mbs_models.flux_trapezoid import generalized_alpha_parameters, new_state
    desc, _, layout, *_ = _setup("torsional")
    plain = K.compile_flux_form(desc, "python")
    turned = K.compile_flux_form(desc, "python", trapezoid=True)
    f, size = layout["fluxes"], layout["size"]
    radius = 0.3
    am, af, gamma = generalized_alpha_parameters(radius)
    c = (1.0 - am) / (2.0 * gamma * (1.0 - af))
    pa, pg = (am - (1.0 - am) * (1.0 - gamma) / gamma) / (1.0 - af), -af / (1.0 - af)
    state, vr = new_state(radius), np.array([3.0, -1.0, -2.0])
    rng = np.random.default_rng(5)
    q0, v0 = _state(layout, "torsional")
    f_prev = g_prev = a_prev = None
    for step in range(4):
        t = step * 4e-5
        calls = 1 if step == 0 else 2
        for call in range(calls):
            q = np.array(q0) + 1e-4 * rng.standard_normal(size)
            v = np.array(v0) + 1e-3 * rng.standard_normal(size)
            rate = np.array(plain.force(t, *q, *v, *plain.arguments, vr)[f:f + 6])
            got = np.array(turned.force(t, *q, *v, *turned.arguments, vr, state)[f:f + 6])
            if step == 0:
                expected = rate
            else:
                expected = c * (rate + f_prev) + pa * a_prev + pg * g_prev
            assert np.allclose(got, expected, rtol=1e-12, atol=1e-12 * np.abs(rate).max())
            last = rate, got
        if step == 0:
            a_prev = last[0]
        else:
            a_prev = (0.5 * (f_prev + last[0]) - (1.0 - gamma) * a_prev) / gamma
        f_prev, g_prev = last
        jp, jt = np.zeros((size, size)), np.zeros((size, size))
        plain.jacobian(t + 4e-5, *q, *v, 1.0, 0.5, *plain.arguments, vr, jp)
        turned.jacobian(t + 4e-5, *q, *v, 1.0, 0.5, *turned.arguments, vr, state, jt)
        assert np.allclose(jt[f:], c * jp[f:], rtol=1e-12, atol=0.0) and np.array_equal(jt[:f], jp[:f])
