"""The flux form's user functions as C builtins (mbs_models.kernel_native): the generated kernel text translated
to C gives, called as Exudyn calls it (once at the start time, then force, Jacobian, force a step), the same
forces, the same Jacobian and the same trapezoidal flux state as the generated text run by Python, to the bit;
the watchdog stops both at the same call; bad input is refused; a text outside the generated subset is not
translated (numba's functions then serve)."""
import copy
import dataclasses

import numpy as np
import pytest

from coupling.presets import get_preset
from electrical.machine_kernel import MachineSource
from mbs_models import kernel_native
from mbs_models import kernels as K
from mbs_models.flux_trapezoid import new_state
from mbs_models.kernel_functions import StepHookStopped, exudyn_flux_form_functions
from mbs_models.kinematics import resolve_mesh_law

PAPER = get_preset("daneshi_far_2012")
# faults that put tables, floor() and int() into the text, and the contact law its branches
FAULTS = [
    {"kind": "stiffness_pulse", "period": 34.0, "offset": 3.0, "width": 1.6,
     "shape": {"kind": "box", "height": 2e8, "edge": 0.05}},
    {"kind": "stiffness_pulse", "period": 17.0, "offset": 1.0, "width": 1.5,
     "shape": {"kind": "table", "values": [0.0, 1e8, 3e8, 2e8, 0.0]}},
    {"kind": "te_pulse", "period": 9.0, "offset": 0.5, "width": 1.0,
     "shape": {"kind": "table", "values": [0.0, 1e-6, 4e-6, 0.0]}},
]


def _kernels(case):
    gen, grid = PAPER.generator, PAPER.grid
    law = resolve_mesh_law(PAPER.gearbox, gen.rotor_inertia, waveform="smoothed")
    machine = MachineSource(gen, grid, theta_ref=0.4, omega_ref=160.0).description()
    own_rotor = case == "own rotor"
    if case == "machine alone":
        desc = K.machine_description(machine)
    elif case == "planar":
        desc = law.description(fidelity="planar")
        desc["ring_body"] = False
    else:
        desc = law.description((160.0, 53.6, -64.0, 0.0), False, "torsional")
        if case == "faults":
            for j, mesh in enumerate(desc["meshes"]):
                mesh["contact_law"] = "contact_loss"
            for j, fault in enumerate(FAULTS):
                desc["meshes"][(3 * j + 1) % len(desc["meshes"])]["modifiers"].append(copy.deepcopy(fault))
    desc["sun_torque"] = machine
    return K.compile_flux_form(desc, "python", own_rotor=own_rotor, trapezoid=True)


def _pair(kern, hook_native=None, hook_python=None):
    """(native force, native Jacobian, its state) and the same from the Python functions, on equal arrays."""
    out = []
    for hook in (hook_native, hook_python):
        vr, state = np.array([3.0, -1.0, -2.0]), new_state(0.3)
        matrix = np.zeros((kern.layout["size"],) * 2)
        if hook is hook_native:
            f, j = kernel_native.flux_form_user_functions(kern, (vr, state), matrix, _watch(hook), 4, None)
        else:
            f, j = exudyn_flux_form_functions(kern, vr, [hook], None, every=8, state=state)
        out.append((f, j, state))
    return out


def _watch(check):
    def watch(mbs, t):
        if check is not None and not check(mbs, t):
            raise StepHookStopped(t)
    return watch


def _states(kern, seed):
    rng = np.random.default_rng(seed)
    size, f = kern.layout["size"], kern.layout["fluxes"]
    psi = np.array([1.2, -0.5, -0.7, 0.9, -0.2, -0.6])
    q0, v0 = rng.normal(0.0, 1e-5, size), rng.normal(0.0, 1e-3, size)
    v0[f:] = psi
    while True:
        q = q0 + rng.normal(0.0, 1e-5, size)
        v = v0 + rng.normal(0.0, 1e-3, size)
        if kern.layout["stage_size"] == 0 or kern.layout["stage_size"] > 9:  # planar: every gear turned a little
            q[:f] += 0.01 * rng.standard_normal(f)
        yield q.tolist(), v.tolist()


def test_a_diverged_state_reads_inside_the_tables():
    """A non-finite or far-off state (a diverging run, before the watchdog sees it) gives non-finite forces,
    never a read outside a fault's tables (which the truncated index would make)."""
    kern = _kernels("faults")
    (fn, jn, _), _ = _pair(kern)
    size = kern.layout["size"]
    for bad in (float("nan"), float("inf"), 1e300, -1e300):
        q, v = [bad] * size, [bad] * size
        assert len(fn(None, 0.5, 0, q, v)) == size
        jn(None, 0.5, 0, q, v, 1.0, 1.0)


@pytest.mark.parametrize("case", ["faults", "own rotor", "planar", "machine alone"])
def test_native_functions_equal_the_generated_text_to_the_bit(case):
    kern = _kernels(case)
    (fn, jn, sn), (fp, jp, sp) = _pair(kern)
    assert type(fn).__name__ == "builtin_function_or_method"
    states = _states(kern, 7)
    h = 4e-5
    for step in range(40):
        t = 0.0123 + step * h
        for call in range(1 if step == 0 else 2):
            q, v = next(states)
            a, b = fn(None, t, 0, q, v), fp(None, t, 0, q, v)
            assert a == b, (step, call)
            if call == 0:
                ma, mb = jn(None, t, 0, q, v, 0.37, 1.9), jp(None, t, 0, q, v, 0.37, 1.9)
                assert np.array_equal(ma, mb) and np.abs(ma).max() > 0.0, step
    assert np.array_equal(sn, sp)
    assert sn[2] == 1.0 and sn[1] == 0.0123 + 39 * h  # the state followed the steps
    # the fluxes' rows are not a copy of anything trivial: they answer the rotor voltage read at every call
    vr = np.array([3.0, -1.0, -2.0])
    f2, _ = kernel_native.flux_form_user_functions(kern, (vr, new_state(0.3)), np.zeros_like(ma), _watch(None), 1,
                                                   None)
    q, v = next(states)
    before = f2(None, 0.0, 0, q, v)
    vr[1] += 1.0
    after = f2(None, 0.0, 0, q, v)
    k = kern.layout["fluxes"] + 4  # the rotor's b phase: dψ/dt = v_r - R i
    assert after[k] - before[k] == pytest.approx(1.0, rel=1e-9)


def test_native_watchdog_stops_at_the_same_call_as_the_python_one():
    kern = _kernels("own rotor")
    calls = {"native": 0, "python": 0}

    def check(name):
        def f(mbs, t):
            calls[name] += 1
            return calls[name] < 3
        return f
    (fn, jn, _), (fp, jp, _) = _pair(kern, check("native"), check("python"))
    stopped = {}
    states = _states(kern, 3)
    for name, jac in (("native", jn), ("python", jp)):
        for k in range(100):
            q, v = next(states)
            try:
                jac(None, 1e-3 * k, 0, q, v, 1.0, 1.0)
            except StepHookStopped as stop:
                stopped[name] = (k, stop.time)
                break
    assert stopped["native"] == stopped["python"] == (11, 0.011)  # every 4th call; the third check says stop


def test_native_functions_refuse_bad_input():
    kern = _kernels("machine alone")
    (fn, jn, _), _ = _pair(kern)
    with pytest.raises(ValueError, match="7 coordinates, expected 7|coordinates, expected 7"):
        fn(None, 0.0, 0, [0.0] * 6, [0.0] * 7)
    with pytest.raises(TypeError, match="takes 5 arguments"):
        fn(None, 0.0, 0, [0.0] * 7)
    with pytest.raises(TypeError, match="must be real number|float"):
        jn(None, 0.0, 0, [0.0] * 7, ["x"] * 7, 1.0, 1.0)
    with pytest.raises(TypeError, match="C-contiguous float64"):
        kernel_native.flux_form_user_functions(kern, (np.zeros(3, dtype=np.float32), new_state(0.3)),
                                               np.zeros((7, 7)), _watch(None), 1, None)
    with pytest.raises(ValueError, match="7 x 7"):
        kernel_native.flux_form_user_functions(kern, (np.zeros(3), new_state(0.3)), np.zeros((6, 6)),
                                               _watch(None), 1, None)


def test_a_text_outside_the_generated_subset_is_not_translated():
    source = "from math import cos\n\ndef force(t, a):\n    x = a ** 2\n    return (x,)\n"
    with pytest.raises(kernel_native.Unsupported, match="Pow"):
        kernel_native.translate(source, {"force": 2})
    with pytest.raises(kernel_native.Unsupported, match="read before"):
        kernel_native.translate("def force(t, a):\n    return (b,)\n", {"force": 2})


def test_compiled_kernels_take_the_native_functions_unless_turned_off(monkeypatch):
    kern = dataclasses.replace(_kernels("machine alone"), backend="numba")  # the same text, as numba's
    vr, state = np.zeros(3), new_state(0.3)
    f, _ = exudyn_flux_form_functions(kern, vr, [None], None, state=state)
    assert type(f).__name__ == "builtin_function_or_method"
    monkeypatch.setenv("GEARSIG_KERNEL_NATIVE", "0")
    f, _ = exudyn_flux_form_functions(kern, vr, [None], None, state=state)
    assert type(f).__name__ == "function"


@pytest.mark.parametrize("backend, builtin", [("c", True), ("python", False)])
def test_the_c_backend_takes_the_native_functions_and_python_does_not(backend, builtin):
    kern = dataclasses.replace(_kernels("machine alone"), backend=backend)
    f, _ = exudyn_flux_form_functions(kern, np.zeros(3), [None], None, state=new_state(0.3))
    assert (type(f).__name__ == "builtin_function_or_method") == builtin


def test_a_run_on_the_c_backend_is_the_python_backends_to_the_bit():
    """The whole fast-profile run (fluxes in the kernel) with the step's user functions as C builtins and as
    the generated text run by Python: the same states to the last bit (the C text keeps every operation's
    order and contracts nothing), and the same line table to the printed digit."""
    from coupling.protocol import RunProtocol
    from coupling.run import run_drivetrain
    protocol = dict(settle_time=0.0, record_time=0.2, resolution=5.0)
    runs = {k: run_drivetrain(PAPER, RunProtocol(kernels=k, **protocol)) for k in ("c", "python")}
    assert {k: r.metadata["solver_statistics"]["kernels"] for k, r in runs.items()} == {"c": "c", "python": "python"}
    # the post-processing is numpy's on both (mbs_models.kernel_cache.compiles_series): the mesh forces too
    for signal in ("T_em", "i_sa", "omega_sun", "F_sp0", "F_rp2"):
        assert np.array_equal(runs["c"].series[signal], runs["python"].series[signal]), signal
    assert [(l.name, round(l.level_db, 2)) for l in runs["c"].lines] == \
        [(l.name, round(l.level_db, 2)) for l in runs["python"].lines]



HISTORY_FAULTS = {(0, "sp"): [FAULTS[0], {"kind": "te_offset", "value": 3e-6}],
                  (1, "rp"): [FAULTS[1], {"kind": "te_sine", "amplitude": 2e-6, "period": 34.0, "phase": 0.7}],
                  (2, "sp"): [FAULTS[2]]}


@pytest.mark.parametrize("ring_turns", [False, True])
def test_compiled_mesh_histories_equal_the_numpy_ones(ring_turns):
    """The history kernel (the run's generated law per mesh, compiled, over every sample, from the coordinates
    relative to the reference motion) against mesh_deflections_and_forces on the absolute angles: faults with
    stiffness and TE pulses, a TE offset and sine, contact loss, geometric phasing, eq. (17)'s TE."""
    from mbs_models.kernel_history import compiled_mesh_history
    from mbs_models.kinematics import mesh_deflections_and_forces
    law = resolve_mesh_law(PAPER.gearbox, PAPER.generator.rotor_inertia, phasing="geometric",
                           contact_law="contact_loss", modifiers=HISTORY_FAULTS)
    assert law.te_amplitudes[0] > 0.0
    n = law.number_of_planets
    m = 2 + n + (1 if ring_turns else 0)
    # reference speeds of a rigid rolling motion (zero deflection), the ring turning at 1.5 rad/s if it may
    c, r = 53.6, (1.5 if ring_turns else 0.0)
    p = c - law.rb_ring * (c - r) / law.rb_planet
    ref = [c - law.rb_planet * (p - c) / law.rb_sun, c] + [p] * n + ([r] if ring_turns else [])
    rng = np.random.default_rng(11)
    t = np.linspace(0.0, 0.8, 20001)
    # the stage turning with its reference motion, meshes pressed by about 1e-5 m and vibrating
    static = np.array([-3e-4, 1e-4] + [2e-4] * n + ([5e-5] if ring_turns else []))
    rates = rng.uniform(200, 4000, m)
    q = static + 1e-4 * np.sin(np.outer(t, rates) + rng.uniform(0, 6, m))
    w = 1e-4 * rates * np.cos(np.outer(t, rates))
    compiled = compiled_mesh_history(law, ref, ring_turns, t, q, w)
    assert compiled is not None
    plain = mesh_deflections_and_forces(law, q + np.array(ref) * t[:, None], w + np.array(ref), t)
    for name in ("deflection_sp", "deflection_rp", "deflection_rate_sp", "deflection_rate_rp", "stiffness_sp",
                 "stiffness_rp", "force_sp", "force_rp"):
        a, b = getattr(compiled, name), getattr(plain, name)
        assert a.shape == b.shape == (t.size, n)
        # the rounding of absolute angles of up to 130 rad: about 1e-14 rad, 1e-15 m on a 1e-5 m deflection
        assert np.abs(a - b).max() <= 1e-8 * np.abs(b).max(), name
    # the contact law acted: teeth apart part of the time, pressed the rest
    for force in (plain.force_sp, plain.force_rp):
        assert 0.001 < (force == 0.0).mean() < 0.9
    # shared among threads (each its own samples, the GIL released) or not, the same numbers
    from mbs_models import kernel_native, kernels
    desc = law.description((ref[0], ref[1], ref[2], ref[-1] if ring_turns else 0.0), ring_turns)
    source, _ = kernels.torsional_history_source(desc)
    rows = kernel_native.history_rows(source, (m, m), 4, n)
    runtime = tuple(kernels.runtime_arguments(desc).values())
    one, three = np.empty((8, t.size, n)), np.empty((8, t.size, n))
    kernel_native.run_rows(rows, t, q, w, runtime, one, threads=1)
    kernel_native.run_rows(rows, t, q, w, runtime, three, threads=3)
    assert np.array_equal(one, three) and np.array_equal(one[6], compiled.force_sp)
    # the compiled path answers None where it cannot serve: planets on different reference speeds
    assert compiled_mesh_history(law, ref[:2] + [p, p + 1.0] + ref[4:], ring_turns, t, q, w) is None


def test_compiled_machine_series_equal_the_numpy_ones():
    """T_em (eq. (9)) and the six phase currents i = L(θ)⁻¹ψ over every sample, from the run kernel's own lines
    compiled (electrical.machine_kernel.compiled_machine_series), against electrical.machine's numpy forms, on
    fluxes read as a strided view (the flux sensor's columns) and a rotor turning through 1600 rad."""
    from electrical.machine import currents, electromagnetic_torque_from_flux
    from electrical.machine_kernel import compiled_machine_series
    gen = PAPER.generator
    rng = np.random.default_rng(4)
    t = np.linspace(0.0, 10.0, 50001)
    angle = 163.9 * t + 1e-3 * np.sin(900.0 * t)
    recorded = np.column_stack([t] + [np.cos(314.16 * t - k * 2.0944) * (1.1 + 0.05 * rng.standard_normal(t.size))
                                      for k in range(6)])
    psi = recorded[:, 1:7]
    assert not psi.flags["C_CONTIGUOUS"]
    out = compiled_machine_series(gen, psi, angle)
    assert out is not None
    t_em, i = out
    theta = gen.pole_pairs * angle
    expected_t, expected_i = electromagnetic_torque_from_flux(gen, psi, theta), currents(gen, psi, theta)
    assert i.shape == expected_i.shape == (t.size, 6)
    assert np.abs(t_em - expected_t).max() <= 1e-10 * np.abs(expected_t).max()
    assert np.abs(i - expected_i).max() <= 1e-10 * np.abs(expected_i).max()
    assert np.abs(expected_t).max() > 1.0 and np.abs(expected_i).max() > 1.0
    assert compiled_machine_series(gen, psi[:, :5], angle) is None


def test_a_returned_force_tuple_that_is_still_held_never_changes():
    """The force function refills its previous tuple in place only when nothing else holds it (Exudyn has
    read it): a tuple the caller keeps keeps its values, one it let go comes back with the new ones."""
    kern = _kernels("machine alone")
    (fn, _, _), _ = _pair(kern)
    states = _states(kern, 5)
    first = fn(None, 0.0, 0, *next(states))
    values = [float(x) for x in first]
    second = fn(None, 1e-4, 0, *next(states))
    assert second is not first and [float(x) for x in first] == values and list(second) != values
    del first
    held = list(second)
    third = fn(None, 2e-4, 0, *next(states))
    fourth_values = list(fn(None, 3e-4, 0, *next(states)))  # third still held: a new tuple, third unchanged
    assert list(third) != held and fourth_values != list(third)


@pytest.mark.parametrize("fidelity", ["torsional", "planar"])
def test_native_pair_functions_equal_the_generated_text_to_the_bit(fidelity):
    """A GRC parallel pair's kernels (with a cracked pinion tooth's stiffness pulse and a TE pulse) as C builtins
    (kernel_native.pair_user_functions) against exudyn_pair_functions' Python functions on the same text."""
    import pathlib

    from coupling.config import load_config
    from mbs_models.kernel_functions import exudyn_pair_functions
    from mbs_models.mesh_law import PulseShape, StiffnessPulse, TransmissionErrorPulse
    from mbs_models.parallel import resolve_parallel_law
    stage = load_config(pathlib.Path(__file__).parent.parent / "examples" / "grc_750kw.toml").gearbox.stages[1]
    law = resolve_parallel_law(stage)
    k = law.mean_stiffness
    law = law.with_modifiers(StiffnessPulse(float(law.teeth_pinion), 3.0, 1.4, PulseShape(height=0.3 * k, edge=0.05)),
                             TransmissionErrorPulse(float(law.teeth_pinion), 5.0, 1.2, PulseShape(height=2e-6, edge=0.1)))
    ref = (0.0, 0.0) if fidelity == "planar" else (12.0, 12.0 * law.rb_1 / law.rb_2)
    kern = K.compile_parallel(dict(law.description(), fidelity=fidelity, reference_speeds=list(ref)), "python")
    fp, jp = exudyn_pair_functions(kern)
    fn, jn = kernel_native.pair_user_functions(kern, np.zeros((kern.size,) * 2), None)
    assert type(fn).__name__ == "builtin_function_or_method"
    rng = np.random.default_rng(9)
    for trial in range(50):
        q, v = rng.uniform(-2e-6, 2e-6, kern.size), rng.uniform(-1e-3, 1e-3, kern.size)
        if fidelity == "planar":
            q[2] = rng.uniform(-3, 3)
            q[5] = q[2] * law.rb_1 / law.rb_2 + rng.uniform(-1e-5, 1e-5)
        t = float(rng.uniform(0.0, 2.0))
        assert fn(None, t, 0, q.tolist(), v.tolist()) == fp(None, t, 0, q.tolist(), v.tolist())
        ma = jn(None, t, 0, q.tolist(), v.tolist(), 0.4, 2.0)
        assert np.array_equal(ma, jp(None, t, 0, q.tolist(), v.tolist(), 0.4, 2.0)) and np.abs(ma).max() > 0.0
