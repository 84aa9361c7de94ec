"""Generated mesh-law kernels (mbs_models.kernels): numba and plain Python give the same numbers, both equal an
independent implementation of the law written here from docs/model.md sections 3 and 9, today's readable
user functions where the laws coincide, and the Jacobian equals finite differences of the forces."""
import copy
import os
import math
import random

import numpy as np
import pytest

from coupling.presets import get_preset
from electrical.machine_kernel import TorqueSource
from mbs_models import kernels as K
from mbs_models.kinematics import planar_mesh_deflections, resolve_mesh_law
from mbs_models.validation import ParameterError

TWO_PI = 2 * math.pi
KA, KB = math.sqrt(2 / 3), 1 / math.sqrt(2)


# --- an independent, loop-written implementation of the described law ------------------------------------

def hann_step(s, e):
    if e == 0.0:
        return 1.0 if s >= 0.0 else 0.0
    if s <= -e / 2:
        return 0.0
    if s >= e / 2:
        return 1.0
    return 0.5 + s / e + math.sin(2 * math.pi * s / e) / (2 * math.pi)


def ref_waveform(wave, x):
    kind = wave["kind"]
    if kind == "constant":
        return wave["value"]
    if kind == "rectangular":
        return wave["high"] if (x % 1.0) < wave["double"] else wave["low"]
    if kind == "fourier":
        return wave["mean"] + sum(a * math.cos(2 * math.pi * (n + 1) * (x - wave["shift"]))
                                  for n, a in enumerate(wave["amplitudes"]))
    if kind == "smoothed":  # the rectangle convolved with a Hann kernel: sum of the edges' steps
        k, d, w = wave["k_min"], wave["double"], wave["width"]
        total = 0.0
        for m in range(math.floor(x) - 2, math.floor(x) + 3):
            total += hann_step(x - m, w) - hann_step(x - m - d, w)
        return k + k * total
    values = wave["values"]
    m = len(values)
    u = (x % 1.0) * m
    j = min(int(u), m - 1)
    return values[j] + (u - j) * (values[(j + 1) % m] - values[j])


def ref_pulse(mod, x):
    """(pulse(s), d pulse/dx) of a periodic modifier."""
    shape, period, width = mod["shape"], mod["period"], mod["width"]
    e = shape.get("edge", 0.0) if shape["kind"] == "box" else 0.0
    s = ((x - mod["offset"] + e / 2) % period) - e / 2
    if shape["kind"] == "box":
        h = shape["height"]

        def dstep(u):
            return 0.0 if e == 0.0 or abs(u) >= e / 2 else (1 + math.cos(2 * math.pi * u / e)) / e
        return h * (hann_step(s, e) - hann_step(s - width, e)), h * (dstep(s) - dstep(s - width))
    v = shape["values"]
    m = len(v) - 1
    if not 0.0 <= s <= width:
        return 0.0, 0.0
    u = s * m / width
    j = min(int(u), m - 1)
    return v[j] + (u - j) * (v[j + 1] - v[j]), (v[j + 1] - v[j]) * m / width


def ref_mesh_stiffness(mesh, x):
    k = ref_waveform(mesh["stiffness"], x)
    for mod in mesh["modifiers"]:
        if mod["kind"] == "stiffness_pulse":
            k -= ref_pulse(mod, x)[0]
    return k


def ref_te(desc, i, ths, thc, thp, thr, ws, wc, wp, wr):
    """(e_sp, ė_sp, e_rp, ė_rp) of eq. (17), both forms, absolute angles."""
    te = desc["te"]
    (es, ep, er), (fs, fp, fr) = te["amplitudes"], te["phases"]
    psi = desc["psi"][i]
    if te["form"] == "paper":
        ap, asn, ar, wpl, wsn, wrn = thp - fp, ths - fs, thr - fr, wp, ws, wr
    else:
        ap, asn, ar = thp - thc - fp, ths - thc - psi - fs, thr - thc - psi - fr
        wpl, wsn, wrn = wp - wc, ws - wc, wr - wc
    e_sp = ep * math.cos(ap) + es * math.cos(asn)
    e_rp = ep * math.cos(ap) + er * math.cos(ar)
    return (e_sp, -ep * math.sin(ap) * wpl - es * math.sin(asn) * wsn,
            e_rp, -ep * math.sin(ap) * wpl - er * math.sin(ar) * wrn)


def ref_force_law(mesh, k, d, v, x, xdot, e, ed):
    for mod in mesh["modifiers"]:
        if mod["kind"] == "te_offset":
            e += mod["value"]
        elif mod["kind"] == "te_pulse":
            p, dp = ref_pulse(mod, x)
            e, ed = e + p, ed + dp * xdot
        elif mod["kind"] == "te_sine":  # a TE turning with its gear: A sin(2π x/P + p)
            arg = 2 * math.pi * x / mod["period"] + mod["phase"]
            e += mod["amplitude"] * math.sin(arg)
            ed += mod["amplitude"] * 2 * math.pi / mod["period"] * math.cos(arg) * xdot
    d, v = d - e, v - ed
    f = k * d + mesh["damping"] * v
    if mesh["contact_law"] == "contact_loss" and (d < 0 or f < 0):
        f = 0.0
    return f


def ref_torque(tq, q_sun, t, psi):
    th = tq["theta_ref"] + tq["pole_pairs"] * (q_sun + tq["omega_ref"] * t)
    sa, sb = KA * (psi[0] - 0.5 * (psi[1] + psi[2])), KB * (psi[1] - psi[2])
    ra, rb = KA * (psi[3] - 0.5 * (psi[4] + psi[5])), KB * (psi[4] - psi[5])
    return tq["kt"] * (sb * (math.cos(th) * ra - math.sin(th) * rb) - sa * (math.sin(th) * ra + math.cos(th) * rb))


def ref_torsional(desc, t, q, v, psi=None):
    n = desc["planets"]
    rbs, rbp, rbr = desc["rb"]
    Os, Oc, Op, Or = desc["reference_speeds"]
    ring = desc["ring_turns"]
    qr, vr = (q[2 + n], v[2 + n]) if ring else (0.0, 0.0)
    zr = desc["phase"]["teeth_ring"]
    phi = zr * ((q[1] + Oc * t) - (qr + Or * t)) / TWO_PI
    phid = zr * ((v[1] + Oc) - (vr + Or)) / TWO_PI
    Q = np.zeros(len(q))
    # δ as a function of the coordinates, gradients g = ∂δ/∂q
    for i in range(n):
        g_sp = np.zeros(len(q))
        g_sp[[0, 1, 2 + i]] = [-rbs, rbs + rbp, -rbp]
        g_rp = np.zeros(len(q))
        g_rp[[1, 2 + i]] = [rbr - rbp, rbp]
        if ring:
            g_rp[2 + n] = -rbr
        te = ref_te(desc, i, q[0] + Os * t, q[1] + Oc * t, q[2 + i] + Op * t, qr + Or * t,
                    v[0] + Os, v[1] + Oc, v[2 + i] + Op, vr + Or)
        for mesh, g, e, ed in ((desc["meshes"][i], g_sp, te[0], te[1]), (desc["meshes"][n + i], g_rp, te[2], te[3])):
            x = phi - mesh["gamma"]
            f = ref_force_law(mesh, ref_mesh_stiffness(mesh, x), g @ q, g @ v, x, phid, e, ed)
            Q -= f * g
    if desc.get("sun_torque"):
        Q[0] += ref_torque(desc["sun_torque"], q[0], t, psi)
    return Q


def ref_planar(desc, t, q, v, psi=None):
    n = desc["planets"]
    rbs, rbp, rbr = desc["rb"]
    ring = desc.get("ring_body", desc["ring_turns"])
    ir = 3 * (2 + n)
    rq = tuple(q[ir:ir + 3]) if ring else (0.0, 0.0, 0.0)
    rv = tuple(v[ir:ir + 3]) if ring else (0.0, 0.0, 0.0)
    zr = desc["phase"]["teeth_ring"]
    phi, phid = zr * (q[5] - rq[2]) / TWO_PI, zr * (v[5] - rv[2]) / TWO_PI
    Q = np.zeros(len(q))
    for i in range(n):
        p = 6 + 3 * i
        d_sp, g_sp, d_rp, g_rp = planar_mesh_deflections(rbs, rbp, rbr, desc["centre_distance"], desc["psi"][i],
                                                         *desc["alpha"], tuple(q[:3]), q[5], tuple(q[p:p + 3]), rq)
        idx_sp = [0, 1, 2, 5, p, p + 1, p + 2]
        idx_rp = [5, p, p + 1, p + 2] + ([ir, ir + 1, ir + 2] if ring else [])
        gsp, grp = np.zeros(len(q)), np.zeros(len(q))
        gsp[idx_sp] = g_sp
        grp[idx_rp] = g_rp[:len(idx_rp)]
        te = ref_te(desc, i, q[2], q[5], q[p + 2], rq[2], v[2], v[5], v[p + 2], rv[2])
        for mesh, d, g, e, ed in ((desc["meshes"][i], d_sp, gsp, te[0], te[1]),
                                  (desc["meshes"][n + i], d_rp, grp, te[2], te[3])):
            x = phi - mesh["gamma"]
            f = ref_force_law(mesh, ref_mesh_stiffness(mesh, x), d, g @ v, x, phid, e, ed)
            Q -= f * g
    if desc.get("sun_torque"):
        Q[2] += ref_torque(desc["sun_torque"], q[2], t, psi)
    return Q


# --- descriptions ---------------------------------------------------------------------------------------

@pytest.fixture(autouse=True)
def _numba_by_its_jit(monkeypatch):
    """numba's kernels here by its JIT alone: compiling each law ahead of time as well (mbs_models.kernel_aot)
    would double the cost on a fresh machine, and tests/test_kernel_cache.py checks that path's numbers; the
    on-disk test below turns it on again."""
    monkeypatch.setenv("GEARSIG_KERNEL_AOT", "0")


@pytest.fixture(scope="module")
def law():
    return resolve_mesh_law(get_preset("daneshi_far_2012").gearbox, 0.43)


# the machine writes its own formula into the kernel (electrical.machine_kernel); a torque description carries it
TORQUE = TorqueSource(2, 1.7).description(theta_ref=0.3, omega_ref=157.0)


def waveforms(law):
    eps, k = law.contact_ratio_rp, law.k_min_rp
    rng = random.Random(3)
    return [
        {"kind": "constant", "value": eps * k},
        {"kind": "rectangular", "low": k, "high": 2 * k, "double": eps - 1},
        law.description()["meshes"][0]["stiffness"],  # fourier
        {"kind": "smoothed", "k_min": k, "double": eps - 1, "width": 0.05},
        {"kind": "table", "values": [k * (1.5 + 0.4 * math.sin(TWO_PI * j / 37) + 0.1 * rng.random())
                                     for j in range(37)]},
    ]


MODIFIERS = [
    {"kind": "stiffness_pulse", "period": 34.0, "offset": 3.0, "width": 1.6,
     "shape": {"kind": "box", "height": 2e8, "edge": 0.05}},
    {"kind": "stiffness_pulse", "period": 70.0, "offset": 0.4, "width": 0.9,
     "shape": {"kind": "box", "height": 1e8, "edge": 0.0}},
    {"kind": "stiffness_pulse", "period": 17.0, "offset": 1.0, "width": 1.5,
     "shape": {"kind": "table", "values": [0.0, 1e8, 3e8, 2e8, 0.0]}},
    {"kind": "te_offset", "value": 3e-6},
    {"kind": "te_pulse", "period": 34.0, "offset": 2.0, "width": 1.2,
     "shape": {"kind": "box", "height": 2e-6, "edge": 0.1}},
    {"kind": "te_pulse", "period": 9.0, "offset": 0.5, "width": 1.0,
     "shape": {"kind": "table", "values": [0.0, 1e-6, 4e-6, 0.0]}},
    {"kind": "te_sine", "amplitude": 2e-6, "period": 34.0, "phase": 0.7},
]


def variant(law, wave, ring_turns=False, contact="linear", form="paper", modifiers=(), gammas=False,
            torque=True, fidelity="torsional", reference=(160.0, 53.6, -64.0, 0.0)):
    desc = law.description(reference, ring_turns, fidelity)
    if torque:
        desc["sun_torque"] = dict(TORQUE)
    for j, mesh in enumerate(desc["meshes"]):
        mesh["stiffness"] = copy.deepcopy(wave)
        mesh["contact_law"] = contact
        if gammas:
            mesh["gamma"] = 0.37 * j % 1.0
    for j, mod in enumerate(modifiers):  # spread the modifiers over the meshes
        desc["meshes"][(3 * j + 1) % len(desc["meshes"])]["modifiers"].append(copy.deepcopy(mod))
    desc["te"] = {"form": form, "amplitudes": [2e-6, 1e-6, 3e-6], "phases": [0.2, -0.4, 1.1]}
    return desc


def states(size, seed, scale=1e-5):
    rng = np.random.default_rng(seed)
    for _ in range(40):
        t = float(rng.uniform(0.0, 11.0))
        q = rng.normal(0.0, scale, size)
        v = rng.normal(0.0, 100 * scale, size)
        psi = rng.normal(0.0, 1.0, 6)
        yield t, q, v, psi


def assert_close(a, b, rel=1e-12, scale=None):
    a, b = np.asarray(a, dtype=float), np.asarray(b, dtype=float)
    scale = np.max(np.abs(b)) if scale is None else scale
    assert np.max(np.abs(a - b)) <= rel * max(scale, 1e-300), (a, b)


def cases(law):
    waves = waveforms(law)
    out = [variant(law, w) for w in waves]
    out.append(variant(law, waves[2], ring_turns=True, contact="contact_loss", form="kinematic",
                       modifiers=MODIFIERS, gammas=True))
    out.append(variant(law, waves[3], modifiers=MODIFIERS, form="kinematic"))
    out.append(variant(law, waves[4], ring_turns=True, modifiers=MODIFIERS[3:], torque=False))
    return out


# --- tests ----------------------------------------------------------------------------------------------

def call_force(kern, t, q, v, psi, torque=True):
    return kern.evaluate_force(t, q, v, psi if torque else ())


@pytest.mark.parametrize("index", range(8))
def test_torsional_kernels_equal_the_described_law(law, index):
    desc = cases(law)[index]
    py = K.compile_kernels(desc, "python")
    # numba compiles a description in about 2 s: the richest cases only (every kind goes through the same
    # emitters, so the plain-Python comparison with the law covers the rest)
    nb = K.compile_kernels(desc, "numba") if K.numba_available() and index in (5, 6) else py
    torque = bool(desc.get("sun_torque"))
    # deflections of a loaded mesh (~1e-5 m) plus noise, so that contact loss switches both ways
    for t, q, v, psi in states(py.size, index, scale=2e-4):
        a = call_force(py, t, q, v, psi, torque)
        b = call_force(nb, t, q, v, psi, torque)
        assert_close(b, a, rel=1e-13)
        assert_close(a, ref_torsional(desc, t, q, v, psi), rel=1e-9)
        ja = py.evaluate_jacobian(t, q, 1.3, 0.7)
        jb = nb.evaluate_jacobian(t, q, 1.3, 0.7)
        assert_close(jb, ja, rel=1e-13)


def gradients(desc):
    n, (rbs, rbp, rbr) = desc["planets"], desc["rb"]
    m = n + (3 if desc["ring_turns"] else 2)
    out = []
    for kind in ("sp", "rp"):
        for i in range(n):
            g = np.zeros(m)
            if kind == "sp":
                g[[0, 1, 2 + i]] = [-rbs, rbs + rbp, -rbp]
            else:
                g[[1, 2 + i]] = [rbr - rbp, rbp]
                if desc["ring_turns"]:
                    g[2 + n] = -rbr
            out.append(g)
    return out


def test_jacobian_is_the_derivative_of_the_forces(law):
    """Constant stiffness, linear law, no TE: K = −∂Q/∂q and D = −∂Q/∂q̇ by central differences."""
    desc = variant(law, waveforms(law)[0], ring_turns=True, torque=False)
    desc["te"]["amplitudes"] = [0.0, 0.0, 0.0]
    kern = K.compile_kernels(desc, "python")
    m = kern.size
    for t, q, v, _ in states(m, 7):
        jk = np.asarray(kern.evaluate_jacobian(t, q, 1.0, 0.0))
        jd = np.asarray(kern.evaluate_jacobian(t, q, 0.0, 1.0))
        h = 1e-7
        eye = np.eye(m) * h
        fd_k = np.column_stack([-(ref_torsional(desc, t, q + e, v) - ref_torsional(desc, t, q - e, v)) / (2 * h)
                                for e in eye])
        fd_d = np.column_stack([-(ref_torsional(desc, t, q, v + e) - ref_torsional(desc, t, q, v - e)) / (2 * h)
                                for e in eye])
        assert_close(jk, fd_k, rel=1e-7)
        assert_close(jd, fd_d, rel=1e-7)


def test_jacobian_takes_each_meshs_stiffness(law):
    """Varying stiffness with faults, geometric phasing: K = Σ k(x) g gᵀ with k of the modified law at each
    mesh's x (no dk/dφ terms, as the readable path's analytic Jacobian)."""
    desc = variant(law, waveforms(law)[2], ring_turns=True, gammas=True, modifiers=MODIFIERS, torque=False)
    kern = K.compile_kernels(desc, "python")
    grads = gradients(desc)
    zr, (_, oc, _, orr) = desc["phase"]["teeth_ring"], desc["reference_speeds"]
    n = desc["planets"]
    for t, q, v, _ in states(kern.size, 8):
        phi = zr * ((q[1] + oc * t) - (q[2 + n] + orr * t)) / TWO_PI
        k = sum(ref_mesh_stiffness(mesh, phi - mesh["gamma"]) * np.outer(g, g)
                for mesh, g in zip(desc["meshes"], grads))
        d = sum(mesh["damping"] * np.outer(g, g) for mesh, g in zip(desc["meshes"], grads))
        # rel 1e-9: the series here takes cos of 2πn·x directly at x ≈ 6e3 cycles, the kernel by recurrence
        assert_close(kern.evaluate_jacobian(t, q, 0.9, 0.3), 0.9 * k + 0.3 * d, rel=1e-9)


@pytest.mark.parametrize("index", [2, 5, 6])
def test_planar_kernels_equal_the_described_law(law, index):
    desc = cases(law)[index]
    desc["fidelity"] = "planar"
    desc["reference_speeds"] = [0.0] * 4
    if desc.get("sun_torque"):
        desc["sun_torque"] = dict(TORQUE, omega_ref=0.0)
    desc["ring_body"] = desc["ring_turns"]
    py = K.compile_kernels(desc, "python")
    nb = K.compile_kernels(desc, "numba") if K.numba_available() and index == 5 else py
    torque = bool(desc.get("sun_torque"))
    size = py.size
    rng = np.random.default_rng(index)
    for _ in range(10):
        t = float(rng.uniform(0, 5))
        q = rng.normal(0.0, 1e-5, size)
        q[2::3] += rng.uniform(-100, 100, size // 3)  # absolute angles
        v = rng.normal(0.0, 1e-3, size)
        v[2::3] += rng.uniform(-100, 100, size // 3)
        psi = rng.normal(0, 1, 6)
        a = call_force(py, t, q, v, psi, torque)
        b = call_force(nb, t, q, v, psi, torque)
        assert_close(b, a, rel=1e-13)
        assert_close(a, ref_planar(desc, t, q, v, psi), rel=1e-8)


def todays_laws():
    """Stage laws as the readable path builds them: every waveform, faults, geometric phasing, contact loss."""
    from mbs_models.mesh_law import TableStiffness
    gb = get_preset("daneshi_far_2012").gearbox
    faults = {(0, "sp"): [MODIFIERS[0], MODIFIERS[5]], (1, "rp"): [MODIFIERS[2], MODIFIERS[3]],
              (2, "sp"): [MODIFIERS[4], MODIFIERS[6]], (2, "rp"): [MODIFIERS[1]]}
    table = TableStiffness(tuple(4e8 * (1.4 + 0.3 * math.cos(TWO_PI * j / 24)) for j in range(24)))
    return [resolve_mesh_law(gb, 0.43),
            resolve_mesh_law(gb, 0.43, waveform="smoothed", phasing="geometric", contact_law="contact_loss",
                             modifiers=faults),
            resolve_mesh_law(gb, 0.43, waveform="rectangular", te_form="kinematic", modifiers=faults),
            resolve_mesh_law(gb, 0.43, stiffness=table, modifiers=faults, contact_law="contact_loss")]


@pytest.mark.parametrize("index", range(4))
def test_kernels_equal_todays_user_functions(index):
    """The kernels give the numbers of the readable path's user functions (mbs_models.stage, planar): the
    grouped torsional force with T_em (electrical.machine.MachineKernel.torque), its analytic Jacobian, and
    the planar connector's force."""
    import exudyn as exu

    from electrical.machine import MachineKernel
    from mbs_models.stage import _grouped_force_function, _grouped_jacobian_function, add_planetary_stage
    law = todays_laws()[index]
    gen = get_preset("daneshi_far_2012").generator
    machine = MachineKernel(gen)
    ring = index % 2 == 1
    ref4 = (160.0, 53.6, -64.0, 0.0)
    desc = law.description(ref4, ring)
    desc["sun_torque"] = TorqueSource(gen.pole_pairs, machine.torque_constant).description(0.25, 160.0)
    psi_now = [0.0] * 6

    def t_em(t, q):
        return machine.torque(0.25 + gen.pole_pairs * q + gen.pole_pairs * 160.0 * t, *psi_now)
    today = _grouped_force_function(law, ring, ref4, sun_torque=t_em)
    today_jac = _grouped_jacobian_function(law, ring, ref4)
    backend = "numba" if K.numba_available() and index == 1 else "python"
    kern = K.compile_kernels(desc, backend)
    for t, q, v, psi in states(kern.size, 11 + index, scale=2e-4):
        psi_now[:] = psi.tolist()
        assert_close(call_force(kern, t, q, v, psi), today(None, t, 0, q.tolist(), v.tolist()), rel=1e-11)
        assert_close(kern.evaluate_jacobian(t, q, 1.1, 0.4),
                     today_jac(None, t, 0, q.tolist(), v.tolist(), 1.1, 0.4), rel=1e-11)
    # planar: the connector's own user function, taken from an Exudyn stage built with the same law
    gb = get_preset("daneshi_far_2012").gearbox
    mbs = exu.SystemContainer().AddSystem()
    items = add_planetary_stage(mbs, gb, fidelity="planar", sun_extra_inertia=0.43, mesh_sensors="none",
                                waveform=law.waveform if law.waveform != "user" else None,
                                phasing="geometric" if index == 1 else None,
                                contact_law=law.contact_law, te_form=law.te_form,
                                stiffness=None if law.waveform != "user" else
                                {"sp": law.meshes_sp[0].stiffness, "rp": law.meshes_rp[0].stiffness},
                                modifiers=None if law.healthy else
                                {(i, kind): list(m.modifiers) for kind, ms in (("sp", law.meshes_sp),
                                                                                ("rp", law.meshes_rp))
                                 for i, m in enumerate(ms) if m.modifiers})
    planar_today = mbs.GetObjectParameter(items.mesh_connectors[0], "forceUserFunction")["function"]
    pdesc = items.law.description(fidelity="planar")
    pdesc["ring_body"] = items.node_ring is not None
    pk = K.compile_kernels(pdesc, "python")
    rng = np.random.default_rng(index)
    for _ in range(20):
        t = float(rng.uniform(0, 5))
        q = rng.normal(0.0, 1e-5, pk.size)
        q[2::3] += rng.uniform(-100, 100, pk.size // 3)
        v = rng.normal(0.0, 1e-3, pk.size)
        assert_close(pk.evaluate_force(t, q, v), planar_today(None, t, 0, q.tolist(), v.tolist()),
                     rel=1e-11)


def test_the_numba_module_is_cached_on_disk(law, tmp_path, monkeypatch):
    """A second process loads the kernels compiled by the first, as an ahead-of-time module: no numba import."""
    pytest.importorskip("numba")
    import subprocess
    import sys
    from mbs_models import kernel_aot
    monkeypatch.setenv("GEARSIG_CACHE_DIR", str(tmp_path))
    monkeypatch.delenv(kernel_aot.AOT_ENVIRONMENT, raising=False)
    desc = variant(law, waveforms(law)[1])
    desc["meshes"][0]["damping"] = 1234.5  # a source no other test has compiled
    # the description travels as JSON; its machine's source object is made again on the other side
    code = ("import json,sys,time; from mbs_models import kernels as K; d=json.loads(sys.argv[1]); "
            "from electrical.machine_kernel import TorqueSource; t=d.get('sun_torque'); "
            "t is None or t.update(source=TorqueSource(t['pole_pairs'], t['kt'])); "
            "s=time.perf_counter(); k=K.compile_kernels(d,'numba'); print(k.path, 'numba' in sys.modules)")
    import json
    data = dict(desc, sun_torque={k: v for k, v in desc["sun_torque"].items() if k != "source"}) \
        if desc.get("sun_torque") else desc
    runs = [subprocess.run([sys.executable, "-c", code, json.dumps(data)], capture_output=True, text=True,
                           check=True, env={**__import__('os').environ}).stdout.split() for _ in range(2)]
    path = runs[0][0]
    assert path.startswith(str(tmp_path)) and runs[1][0] == path
    name = os.path.basename(path)[:-3]
    if kernel_aot.unavailable_reason(str(tmp_path), name) is None:
        assert os.path.exists(kernel_aot.module_path(str(tmp_path), name))
        assert runs[1][1] == "False"  # the second process never imported numba
    else:  # no C compiler here: numba's own JIT cache serves
        assert (tmp_path / "__pycache__").is_dir() and any(p.suffix == ".nbi" for p in (tmp_path / "__pycache__").iterdir())


def test_bad_descriptions_are_refused(law):
    desc = variant(law, waveforms(law)[0])
    bad = copy.deepcopy(desc)
    bad["meshes"][0]["stiffness"] = {"kind": "triangle"}
    with pytest.raises(ParameterError, match="stiffness.kind"):
        K.compile_kernels(bad, "python")
    bad = copy.deepcopy(desc)
    bad["meshes"][1]["modifiers"] = [{"kind": "stiffness_pulse", "period": 0.0, "offset": 0.0, "width": 1.0,
                                      "shape": {"kind": "box", "height": 1.0}}]
    with pytest.raises(ParameterError, match="period"):
        K.compile_kernels(bad, "python")
    bad = copy.deepcopy(desc)
    bad["meshes"][0]["stiffness"] = None
    with pytest.raises(ParameterError, match="no kernel"):
        K.compile_kernels(bad, "python")
    with pytest.raises(ParameterError, match="kernels"):
        K.resolve_backend("fortran")
    unknown = copy.deepcopy(desc)
    unknown["meshes"][2]["modifiers"] = [{"kind": "te_wobble", "amplitude": 1e-6}]
    assert K.supports(desc) and not K.supports(unknown) and not K.supports(None)


def test_kernel_backends_give_the_readable_fast_path_run():
    """A whole drive-train run (fast profile) with the numba kernels, the plain-Python kernels and the
    readable user functions: the same states, because they evaluate the same law (within 1e-7 relative: the
    bodies round differently, 1e-16, and Newton's tolerance of 1e-8 lets that grow to about 3e-9 in 0.2 s)."""
    from coupling.protocol import RunProtocol
    from coupling.run import run_drivetrain
    params = get_preset("daneshi_far_2012")
    # the separate flux equations on every backend ('none' has no kernel to carry the fluxes)
    runs = {k: run_drivetrain(params, RunProtocol(settle_time=0.0, record_time=0.2, resolution=5.0, kernels=k,
                                                  flux_equations="separate"))
            for k in (("numba", "python", "none") if K.numba_available() else ("python", "none"))}
    assert {k: r.metadata["solver_statistics"]["kernels"] for k, r in runs.items()} == {k: k for k in runs}
    base = runs["none"].series
    for name, run in runs.items():
        for signal in ("T_em", "i_sa", "F_sp0", "F_rp2"):
            scale = np.max(np.abs(base[signal]))
            assert np.max(np.abs(run.series[signal] - base[signal])) <= 1e-7 * scale, (name, signal)


def test_a_users_stiffness_function_keeps_the_readable_path():
    import exudyn as exu

    from mbs_models.stage import add_planetary_stage
    gb = get_preset("daneshi_far_2012").gearbox
    mbs = exu.SystemContainer().AddSystem()
    items = add_planetary_stage(mbs, gb, sun_extra_inertia=0.43, mesh_sensors="none", reference_motion=True,
                                analytic_jacobian=True, kernels="auto",
                                stiffness=lambda x: 5e8 + 1e8 * math.cos(TWO_PI * x))
    assert items.law.description() is None and items.extra["kernels"] is None
    function = mbs.GetObjectParameter(items.mesh_connectors[0], "forceUserFunction")["function"]
    assert function.__qualname__.startswith("_grouped_force_function")


@pytest.mark.parametrize("unbalanced", [False, True])
def test_flux_system_kernel_is_eq_6_with_the_voltage_column(unbalanced):
    """The generated 7x7 system of the fast pre-step: A(θ) = A₀ + cos θ A_c + sin θ A_s from the inverse
    inductance parts, and the unit coordinate's column the grid voltage of electrical.grid.voltage_function."""
    import dataclasses

    from coupling.generator import flux_system_function
    from electrical.grid import voltage_function
    from electrical.machine import inverse_inductance_parts
    from electrical.parameters import VoltageHarmonic
    params = get_preset("daneshi_far_2012")
    grid = params.grid
    if unbalanced:
        grid = dataclasses.replace(grid, phase_amplitudes=(1.0, 0.97, 1.02), phase_shifts=(0.0, 0.01, -0.02),
                                   harmonics=(VoltageHarmonic(5, 0.03, 0.4), VoltageHarmonic(7, 0.01, -1.0)))
    gen = params.generator
    g0, gc, gs = inverse_inductance_parts(gen)
    r = np.repeat([gen.stator_resistance, gen.rotor_resistance], 3)[:, None]
    voltage = voltage_function(grid)
    for backend in ("python", "numba") if K.numba_available() and unbalanced else ("python",):
        system = flux_system_function(-r * g0, -r * gc, -r * gs, grid, backend)
        for theta, t in ((0.3, 0.0), (-2.1, 0.0123), (40.0, 7.77)):
            a = np.full((7, 7), np.nan)  # the kernel fills every entry, zeros included
            system(theta, t, a)
            expected = -r * (g0 + math.cos(theta) * gc + math.sin(theta) * gs)
            assert_close(a[:6, :6], expected, rel=1e-13)
            assert_close(a[:3, 6], voltage(t), rel=1e-13)
            assert not a[3:, 6].any() and not a[6].any()


def test_one_kernel_serves_every_operating_point(law):
    """The reference speeds and the torque's θ_ref, P·Ω are arguments: a load sweep compiles once."""
    a = variant(law, waveforms(law)[2], reference=(160.0, 53.6, -64.0, 0.0))
    b = variant(law, waveforms(law)[2], reference=(150.0, 50.1, -60.0, 0.0))
    b["sun_torque"] = dict(TORQUE, theta_ref=1.1, omega_ref=150.0)
    assert K.stage_source(a)[0] == K.stage_source(b)[0]
    ka, kb = K.compile_kernels(a, "python"), K.compile_kernels(b, "python")
    t, q, v, psi = next(states(ka.size, 3))
    assert_close(kb.evaluate_force(t, q, v, psi), ref_torsional(b, t, q, v, psi), rel=1e-9)
    assert ka.force_arguments != kb.force_arguments


def test_planar_drive_train_with_the_kernel_equals_the_readable_one():
    """The planar fidelity's connector with the generated planar force (its Jacobian numerical, as before)
    gives the readable function's run."""
    from coupling.protocol import RunProtocol
    from coupling.run import run_drivetrain
    params = get_preset("daneshi_far_2012")
    runs = {k: run_drivetrain(params, RunProtocol(settle_time=0.0, record_time=0.1, resolution=10.0, kernels=k,
                                                  search_hz=5.0, flux_equations="separate"), fidelity="planar",
                             reduce_rigid_supports=False)
            for k in ("auto", "none")}
    assert runs["none"].metadata["solver_statistics"]["kernels"] == "none"
    assert runs["auto"].metadata["solver_statistics"]["kernels"] in ("numba", "c", "python")
    for signal in ("T_em", "i_sa", "F_sp0", "F_rp1"):
        base = runs["none"].series[signal]
        assert np.max(np.abs(runs["auto"].series[signal] - base)) <= 1e-7 * np.max(np.abs(base)), signal
    fast = runs["auto"].metadata["solver_statistics"]["solve_wall_s"]
    print("planar solve [s]: kernel", fast, "readable", runs["none"].metadata["solver_statistics"]["solve_wall_s"])
