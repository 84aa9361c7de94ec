"""The user functions as C++ functions that Exudyn calls without entering Python (mbs_models.kernel_cpp): the
same forces, Jacobian and trapezoidal flux state as the C builtins (and so as the generated text) to the bit,
called as Exudyn calls them; a run with them gives the C builtins' run to the bit and says so in its statistics;
Exudyn really calls them directly; the slots are given back; and when the tier is off or its build or check
fails, the C builtins serve and the run says why."""
import dataclasses
import os

import numpy as np
import pytest

from mbs_models import kernel_cpp, kernel_native
from mbs_models.flux_trapezoid import new_state
from mbs_models.kernel_functions import exudyn_flux_form_functions

try:
    import pybind11  # noqa: F401  (the tier's build-time need: the 'fast' extra)
    HAVE_PYBIND11 = True
except ImportError:
    HAVE_PYBIND11 = False

@pytest.fixture
def tier():
    """The shim, built before the test (or waited for while another test process builds it: on a fresh cache
    the first user builds it, about 10 s of g++); the test is skipped where the tier is unavailable."""
    if not HAVE_PYBIND11 or kernel_cpp.shim(wait=True) is None:
        pytest.skip(f"the C++ tier is unavailable here: {kernel_cpp.unavailable_reason()}")


needs_tier = pytest.mark.usefixtures("tier")


def _flux_kernels(case):
    from test_kernel_native import _kernels  # the same kernels as the C builtins' tests (faults, planar)
    return _kernels(case)


def _system():
    import exudyn as exu
    return exu.SystemContainer().AddSystem()


@needs_tier
@pytest.mark.parametrize("case", ["faults", "planar", "machine alone"])
def test_direct_functions_equal_the_builtins_to_the_bit(case):
    """Called through pybind11's own entry (the system cast to Exudyn's C++ object), the C++ functions run the
    builtins' C bodies on plain arrays: forces, Jacobian and the trapezoidal state's history equal them to the
    bit, over Exudyn's call pattern (force, Jacobian, force a step)."""
    from test_kernel_native import _states, _watch
    kern = _flux_kernels(case)
    size = kern.layout["size"]
    made = []
    for direct in (True, False):
        vr, state, matrix = np.array([3.0, -1.0, -2.0]), new_state(0.3), np.zeros((size, size))
        f, j = kernel_native.flux_form_user_functions(kern, (vr, state), matrix, _watch(None), 4, None, direct=direct)
        made.append((f, j, state))
    (fd, jd, sd), (fb, jb, sb) = made
    assert kernel_native.user_function_tier(fd) == "c++" and kernel_native.user_function_tier(fb) == "c"
    mbs = _system()
    states = _states(kern, 5)
    for step in range(30):
        t = 0.02 + step * 4e-5
        for call in range(2):
            q, v = next(states)
            assert tuple(fd(mbs, t, 0, q, v)) == tuple(fb(None, t, 0, q, v)), (step, call)
            if call == 0:
                md, mb = jd(mbs, t, 0, q, v, 0.37, 1.9), jb(None, t, 0, q, v, 0.37, 1.9)
                assert md is not mb and np.array_equal(md, mb) and np.abs(md).max() > 0.0
    assert np.array_equal(sd, sb) and sd[2] == 1.0
    with pytest.raises(Exception, match=f"{size - 1} coordinates, expected {size}"):
        fd(mbs, 0.0, 0, [0.0] * (size - 1), [0.0] * size)


@needs_tier
@pytest.mark.parametrize("fidelity", ["torsional", "planar"])
def test_direct_pair_functions_equal_the_builtins_to_the_bit(fidelity):
    """A GRC parallel pair's kernels (the short form of the chain's run below): the C++ functions against the C
    builtins on the same text."""
    import pathlib

    from coupling.config import load_config
    from mbs_models import kernels as K
    from mbs_models.parallel import resolve_parallel_law
    stage = load_config(pathlib.Path(__file__).parent.parent / "examples" / "grc_750kw.toml").gearbox.stages[1]
    law = resolve_parallel_law(stage)
    ref = (0.0, 0.0) if fidelity == "planar" else (12.0, 12.0 * law.rb_1 / law.rb_2)
    kern = K.compile_parallel(dict(law.description(), fidelity=fidelity, reference_speeds=list(ref)), "python")
    fd, jd = kernel_native.pair_user_functions(kern, np.zeros((kern.size,) * 2), None, direct=True)
    fb, jb = kernel_native.pair_user_functions(kern, np.zeros((kern.size,) * 2), None)
    assert kernel_native.user_function_tier(jd) == "c++"
    mbs = _system()
    rng = np.random.default_rng(3)
    for trial in range(30):
        q, v = rng.uniform(-2e-6, 2e-6, kern.size).tolist(), rng.uniform(-1e-3, 1e-3, kern.size).tolist()
        t = float(rng.uniform(0.0, 2.0))
        assert tuple(fd(mbs, t, 0, q, v)) == tuple(fb(None, t, 0, q, v))
        md = jd(mbs, t, 0, q, v, 0.4, 2.0)
        assert np.array_equal(md, jb(None, t, 0, q, v, 0.4, 2.0)) and np.abs(md).max() > 0.0


@needs_tier
@pytest.mark.parametrize("fidelity", ["torsional", "planar"])
def test_direct_stage_functions_equal_the_generated_text_to_the_bit(fidelity):
    """A stage's kernels without T_em (the GRC chain's first stage; the torsional Jacobian takes Ω_c, Ω_r
    instead of the rates, through a C adapter): exudyn_force_function and exudyn_jacobian_function of compiled
    kernels as C++ functions, against the same text run by Python."""
    from coupling.presets import get_preset
    from mbs_models import kernels as K
    from mbs_models.kernel_functions import exudyn_force_function, exudyn_jacobian_function
    from mbs_models.kinematics import resolve_mesh_law
    from test_kernel_native import FAULTS
    p = get_preset("daneshi_far_2012")
    law = resolve_mesh_law(p.gearbox, p.generator.rotor_inertia, waveform="smoothed")
    if fidelity == "planar":
        desc = law.description(fidelity="planar")
        desc["ring_body"] = False
    else:
        desc = law.description((160.0, 53.6, -64.0, 0.0), False, "torsional")
        desc["meshes"][1]["modifiers"].append(dict(FAULTS[1]))
    python = K.compile_kernels(desc, "python")
    compiled = dataclasses.replace(python, backend="numba")  # the same text, as numba's
    m = python.size
    fd, jd = exudyn_force_function(compiled), exudyn_jacobian_function(compiled)
    fp = exudyn_force_function(python)
    if fidelity == "planar":  # the planar Jacobian takes the pairs' arguments (mbs_models.stage_functions)
        from mbs_models.kernel_functions import PairKernels, exudyn_pair_functions
        _, jp = exudyn_pair_functions(PairKernels("python", python.source, python.force, python.jacobian, m,
                                                  python.force_arguments))
    else:
        jp = exudyn_jacobian_function(python)
    assert kernel_native.user_function_tier(fd) == kernel_native.user_function_tier(jd) == "c++"
    assert exudyn_force_function(compiled, record=[None] * 3).__name__ == "plain_recorded"  # a record: Python
    mbs = _system()
    rng = np.random.default_rng(11)
    for trial in range(30):
        q, v = rng.uniform(-1e-5, 1e-5, m), rng.uniform(-1e-3, 1e-3, m)
        if fidelity == "planar":
            q[2::3] += rng.uniform(-3, 3, m // 3)
        t = float(rng.uniform(0.0, 2.0))
        q, v = q.tolist(), v.tolist()
        assert tuple(fd(mbs, t, 0, q, v)) == tuple(fp(None, t, 0, q, v))
        md = jd(mbs, t, 0, q, v, 0.4, 2.0)
        assert np.array_equal(md, jp(None, t, 0, q, v, 0.4, 2.0)) and np.abs(md).max() > 0.0


@needs_tier
def test_direct_stage_functions_give_the_readable_functions():
    """The C++ stage functions (a turning ring, geometric phasing, contact loss and faults: test_kernels'
    richest law) against the readable path's grouped force and analytic Jacobian (mbs_models.stage_functions),
    to the bodies' rounding (1e-11 of the largest value, as the kernels' own check)."""
    from test_kernels import assert_close, states, todays_laws

    from mbs_models import kernels as K
    from mbs_models.kernel_functions import exudyn_force_function, exudyn_jacobian_function
    from mbs_models.stage_functions import _grouped_force_function, _grouped_jacobian_function
    law, ring, ref4 = todays_laws()[1], True, (160.0, 53.6, -64.0, 0.0)
    kern = K.compile_kernels(law.description(ref4, ring), "c")
    fd, jd = exudyn_force_function(kern), exudyn_jacobian_function(kern)
    assert kernel_native.user_function_tier(fd) == kernel_native.user_function_tier(jd) == "c++"
    readable, readable_jacobian = _grouped_force_function(law, ring, ref4), _grouped_jacobian_function(law, ring, ref4)
    mbs = _system()
    for t, q, v, _ in states(kern.size, 5, scale=2e-4):
        q, v = q.tolist(), v.tolist()
        assert_close(fd(mbs, t, 0, q, v), readable(None, t, 0, q, v), rel=1e-11)
        assert_close(jd(mbs, t, 0, q, v, 1.1, 0.4), readable_jacobian(None, t, 0, q, v, 1.1, 0.4), rel=1e-11)


@needs_tier
def test_slots_are_given_back_when_the_functions_die():
    import gc
    kern = _flux_kernels("machine alone")
    shim = kernel_cpp.shim()
    before = shim.slots_in_use()
    f, j = kernel_native.flux_form_user_functions(kern, (np.zeros(3), new_state(0.3)), np.zeros((7, 7)), None, 1,
                                                  None, direct=True)
    assert shim.slots_in_use() == before + 1
    del f
    gc.collect()
    assert shim.slots_in_use() == before + 1  # the Jacobian still holds the slot
    del j
    gc.collect()
    assert shim.slots_in_use() == before
    # every slot taken: the builtins serve (a run still runs), and a slot given back is taken again
    held = []
    while shim.slots_in_use() < kernel_cpp.SLOTS:
        held.append(kernel_native.flux_form_user_functions(kern, (np.zeros(3), new_state(0.3)), np.zeros((7, 7)),
                                                           None, 1, None, direct=True))
    f, _ = kernel_native.flux_form_user_functions(kern, (np.zeros(3), new_state(0.3)), np.zeros((7, 7)), None, 1,
                                                  None, direct=True)
    assert kernel_native.user_function_tier(f) == "c"
    held.pop()
    f, _ = kernel_native.flux_form_user_functions(kern, (np.zeros(3), new_state(0.3)), np.zeros((7, 7)), None, 1,
                                                  None, direct=True)
    assert kernel_native.user_function_tier(f) == "c++"


def _short_run(grc=False):
    from coupling.presets import get_preset
    from coupling.protocol import RunProtocol
    from coupling.run import run_drivetrain
    if grc:
        import pathlib

        from coupling.config import load_config
        params = load_config(pathlib.Path(__file__).parent.parent / "examples" / "grc_750kw.toml")
    else:
        params = get_preset("daneshi_far_2012")
    record = 0.05  # the 'c' backend by name (the generated text's C builtins, no numba compile)
    return run_drivetrain(params, RunProtocol(settle_time=0.02, record_time=record, resolution=1 / record,
                                              kernels="c"))


def _same_run(a, b):
    assert a.metadata["mean_torque_Nm"] == b.metadata["mean_torque_Nm"]
    names = [k for k in a.series if k in ("T_em", "i_sa") or k.startswith("F_")]
    assert len(names) >= 3
    for name in names:
        assert np.array_equal(a.series[name], b.series[name]), name


@needs_tier
@pytest.mark.parametrize("grc", [False, pytest.param(True, marks=pytest.mark.slow)], ids=["paper", "grc chain"])
def test_a_run_with_the_direct_functions_is_the_builtins_run(monkeypatch, grc):
    """The paper's stage (flux form) and the GRC chain (its planetary stage's kernels, its parallel pairs', the
    generator's own connector): the same series to the bit as with the C builtins, and the statistics name the
    tier that ran."""
    direct = _short_run(grc)
    tiers = direct.metadata["solver_statistics"]["user_functions_by_connector"]
    # the chain's first planetary stage carries no fluxes: its own kernels' C++ functions
    expected = {"gearbox_s1_meshes": "c++", "gearbox_s2_mesh": "c++", "gearbox_s3_mesh": "c++",
                "generator_machine": "c++"} if grc else {"stage_meshes": "c++"}
    assert tiers == expected
    monkeypatch.setenv("GEARSIG_KERNEL_CPP", "0")
    builtins = _short_run(grc)
    stats = builtins.metadata["solver_statistics"]
    assert set(stats["user_functions_by_connector"].values()) <= {"c", "python"}
    assert stats["user_functions_note"] == "GEARSIG_KERNEL_CPP=0"
    _same_run(direct, builtins)


@needs_tier
def test_the_shim_passes_its_check_in_a_child_process():
    """The check a new shim must pass before it is used: Exudyn calls its functions directly (none through
    Python), the trajectory equals Python functions' to the bit, the system object seen from C++ is the solver's,
    and an exception in the Jacobian stops the solver; a broken shim fails the check without harming this
    process."""
    path = kernel_cpp.shim().__file__
    kernel_cpp._verify(path)
    with pytest.raises(RuntimeError, match="check of the C\\+\\+ user functions failed"):
        kernel_cpp._verify(os.path.join(os.path.dirname(path), "missing" + os.path.basename(path)))


def test_a_failed_build_leaves_the_builtins_and_says_why(monkeypatch, tmp_path):
    """No C++ compiler (or a failed compile or check): the reason is recorded beside the shim, the C builtins
    serve, and the next process does not try again."""
    if not HAVE_PYBIND11:
        pytest.skip("pybind11 is not installed: the tier is off for that reason (checked below)")
    monkeypatch.setenv("GEARSIG_CACHE_DIR", str(tmp_path))
    monkeypatch.setattr(kernel_cpp, "_SHIM_MODULE", [])
    from mbs_models import c_compiler
    monkeypatch.setattr(c_compiler, "cxx_compiler", lambda: (_ for _ in ()).throw(RuntimeError("no C++ compiler")))
    from test_kernel_native import _kernels
    kern = dataclasses.replace(_kernels("machine alone"), backend="numba")
    f, _ = exudyn_flux_form_functions(kern, np.zeros(3), [None], None, state=new_state(0.3))
    assert kernel_native.user_function_tier(f) == "c"
    assert "no C++ compiler" in kernel_cpp.unavailable_reason()
    monkeypatch.setattr(kernel_cpp, "_SHIM_MODULE", [])
    monkeypatch.setattr(kernel_cpp, "_compile", lambda path: pytest.fail("tried to build again"))
    assert kernel_cpp.shim() is None


def test_the_tier_is_off_by_its_switch_or_without_pybind11(monkeypatch):
    from test_kernel_native import _kernels
    kern = dataclasses.replace(_kernels("machine alone"), backend="numba")
    monkeypatch.setenv("GEARSIG_KERNEL_CPP", "0")
    f, j = exudyn_flux_form_functions(kern, np.zeros(3), [None], None, state=new_state(0.3))
    assert kernel_native.user_function_tier(f) == kernel_native.user_function_tier(j) == "c"
    assert kernel_cpp.unavailable_reason() == "GEARSIG_KERNEL_CPP=0"
    monkeypatch.delenv("GEARSIG_KERNEL_CPP")
    monkeypatch.setattr(kernel_cpp, "_SHIM_MODULE", [])
    monkeypatch.setattr(kernel_cpp, "_versions", lambda: None)
    f, _ = exudyn_flux_form_functions(kern, np.zeros(3), [None], None, state=new_state(0.3))
    assert kernel_native.user_function_tier(f) == "c"
    assert "pybind11" in kernel_cpp.unavailable_reason()


def test_while_another_process_builds_the_shim_the_builtins_serve_and_the_next_use_asks_again(monkeypatch, tmp_path):
    """A pool's workers on a fresh cache: the one that holds the build lock builds the shim (about 10 s of
    g++); the others neither wait nor build it again, their runs take the C builtins, and they look again at
    their next run."""
    if not HAVE_PYBIND11:
        pytest.skip("pybind11 is not installed")
    fcntl = pytest.importorskip("fcntl")
    monkeypatch.setenv("GEARSIG_CACHE_DIR", str(tmp_path))
    monkeypatch.setattr(kernel_cpp, "_SHIM_MODULE", [])
    monkeypatch.setattr(kernel_cpp, "_compile", lambda path: pytest.fail("built while another process builds"))
    path = kernel_cpp.shim_path(str(tmp_path))
    os.makedirs(os.path.dirname(os.path.dirname(path)), mode=0o700, exist_ok=True)
    lock = os.path.join(os.path.dirname(os.path.dirname(path)), os.path.basename(os.path.dirname(path)) + ".lock")
    with open(lock, "a") as other:  # another open file: its lock excludes ours as another process's would
        fcntl.flock(other, fcntl.LOCK_EX)
        assert kernel_cpp.shim() is None
        assert kernel_cpp._SHIM_MODULE == []  # not remembered as unavailable
        assert kernel_cpp.unavailable_reason() is None
    built = []
    monkeypatch.setattr(kernel_cpp, "_compile", lambda path: built.append(path))
    kernel_cpp.shim()  # the lock is free: this process builds it (here: the stand-in records the call)
    assert built == [path]
