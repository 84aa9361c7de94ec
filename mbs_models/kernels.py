"""Mesh-law kernels: straight-line float code generated from a stage's law description (docs/model.md section 12).

The built-in mesh laws (stiffness waveforms, transmission error, damping, contact loss, fault modifiers) are
described by a plain dict (``StageMeshLaw.description()``; the format is in :func:`check_description`). From
it this module writes the source of three functions once, with every constant bound as a literal, the Fourier
series unrolled and the planets' loops written out:

* ``force(t, q_0..q_{m−1}, v_0..v_{m−1}[, ψ_sa..ψ_rc], Ω_s, Ω_c, Ω_p, Ω_r[, θ_ref, PΩ])`` → tuple of the m
  generalized mesh forces
  Q_j = −Σ F ∂δ/∂q_j [N·m] of the torsional stage, plus T_em on the sun when the description has a
  ``sun_torque`` (the six flux linkages ψ [Wb] are then the last arguments);
* ``jacobian(t, q_0..q_{m−1}, f_ode2, f_ode2_t, Ω_c, Ω_r)`` → m×m array f_ode2·K + f_ode2_t·D with
  K = Σ k g gᵀ, D = Σ d g gᵀ over the 2N meshes (g = ∂δ/∂q): the approximations of the readable path's
  analytic Jacobian (no dk/dφ·δ, TE, contact-loss or T_em terms; they change how Newton converges, not what
  it converges to);
* for the planar fidelity ``force(t, q_0.., v_0..[, ψ.., θ_ref, PΩ])`` with the Lin–Parker deflections of
  :func:`mbs_models.kinematics.planar_mesh_deflections`, Q = −F ∂δ/∂q.

* the flux form (:func:`flux_form_source`): the stage's forces, T_em and the machine's flux equations in one
  connector whose last six coordinates carry the fluxes as velocities, with a full analytic Jacobian (the
  machine's formulas are written by its own source, :mod:`electrical.machine_kernel`).

The constants that change with the operating point (reference speeds, the torque's θ_ref and P·Ω) are
trailing arguments (:func:`runtime_arguments`), so one compiled kernel serves every load of a sweep.
Where things live: the description's check in :mod:`mbs_models.kernel_laws`, the law's pieces as source in
:mod:`mbs_models.kernel_emit`, a parallel pair's kernels in :mod:`mbs_models.kernel_parallel`, the
code-generation helpers in :mod:`mbs_models.codegen`, loading, numba and the private on-disk cache in
:mod:`mbs_models.kernel_cache`, the loaded kernels and their Exudyn user functions
in :mod:`mbs_models.kernel_functions`; this module composes a stage's kernels. Why generated code: in the
Exudyn user functions the bodies, not the crossing into Python, cost the time (a 5-coordinate call costs about
0.3 µs to enter; the readable force body about 7 µs), and the same law written as straight-line floats costs
4 µs in Python and about 1 µs compiled.

Conventions (docs/model.md sections 3 and 9): one phase per stage φ = Z_r (θ_c − θ_r)/2π [cycles] with
absolute angles θ = q + Ω t; a mesh with offset γ sees x = φ − γ. Deflections δ_sp = rb_s(θ_c − θ_s) −
rb_p(θ_i − θ_c), δ_rp = rb_r(θ_c − θ_r) + rb_p(θ_i − θ_c) from the coordinates q (the rigid motion has
none); δ − e with e the TE (17) plus the te modifiers; F = k δ + d δ̇, and with 'contact_loss' F = 0 while
δ < 0, F = max(F, 0).
"""
from __future__ import annotations

import math

from .codegen import HEADER as _HEADER  # noqa: F401  (the public helpers live in mbs_models.codegen)
from .codegen import TWO_PI as _TWO_PI
from .codegen import Writer as _Writer
from .codegen import assemble as _assemble
from .codegen import literal as _lit
from .codegen import merge as _merge
from . import flux_trapezoid as _flux_trapezoid
from .kernel_bearings import emit_planar_bearings
from .kernel_planar_minimal import emit_planar_minimal, minimal_indices, minimal_size
from .kernel_cache import (AUTO_ENVIRONMENT, BACKENDS, KERNEL_CHOICES, cache_directory, load_source,  # noqa: F401
                           numba_available, resolve_backend)
from .kernel_laws import (MODIFIER_KINDS, SHAPE_KINDS, SUN_TORQUE_KINDS, WAVEFORM_KINDS,  # noqa: F401
                          check_description, supports)
from .kernel_emit import (_emit_force_law, _emit_planet_te, _emit_pulse, _emit_step, _emit_stiffnesses,  # noqa: F401
                          _emit_te_base, _emit_te_modifiers, _emit_waveform, _freeze, _freeze_value,
                          _has_te_modifiers)
from .validation import ParameterError


def _machine(torque: dict, fluxes: bool = False):
    """The source object a machine description carries (``electrical.machine_kernel.TorqueSource``, or
    ``MachineSource`` with ``fluxes``): the machine writes its own formulas (T_em, flux rates, their
    derivatives) into the kernel; this generator only places them on the rotor coordinate."""
    source = torque.get("source") if isinstance(torque, dict) else None
    needs = ("emit_torque",) + (("emit_flux_rates", "emit_jacobian_parts") if fluxes else ())
    if source is None or not all(hasattr(source, m) for m in needs):
        raise ParameterError("description.sun_torque.source", type(source).__name__,
                             "a machine description needs the source object that writes its formulas "
                             "(electrical.machine_kernel.TorqueSource/MachineSource.description())")
    return source


def _emit_sun_torque(w: _Writer, torque: dict, q_sun: str) -> str:
    """T_em [N·m] on the rotor coordinate ``q_sun``, written by the machine's own source."""
    return _machine(torque).emit_torque(w, q_sun)


_FLUX_ARGS = ("psa", "psb", "psc", "pra", "prb", "prc")



def runtime_arguments(desc: dict) -> dict[str, float]:
    """The constants a force kernel takes as trailing arguments instead of literals, {name: value}: those that
    change with the operating point (the reference speeds Ω_s, Ω_c, Ω_p, Ω_r [rad/s]; the sun torque's θ_ref
    [rad] and P·Ω [rad/s]), so that one compiled kernel serves every load of a sweep."""
    out: dict[str, float] = {}
    if desc["fidelity"] == "torsional":
        out.update(zip(("Os", "Oc", "Op", "Or"), (float(x) for x in desc.get("reference_speeds", (0.0,) * 4))))
    torque = desc.get("sun_torque")
    if torque:
        out["th0"] = float(torque.get("theta_ref", 0.0))
        out["pom"] = float(torque["pole_pairs"]) * float(torque.get("omega_ref", 0.0))
    return out


def _torsional_size(desc: dict) -> int:
    return int(desc["planets"]) + (3 if desc.get("ring_turns") else 2)


def torsional_force_source(desc: dict, name: str = "force") -> str:
    """Source of ``force(t, q.., v..[, ψ..])`` → tuple of generalized forces of the torsional stage (see module)."""
    check_description(desc)
    m = _torsional_size(desc)
    torque = desc.get("sun_torque")
    tables: list[str] = []
    w = _Writer(tables)
    args = ["t"] + [f"q{j}" for j in range(m)] + [f"v{j}" for j in range(m)] + (list(_FLUX_ARGS) if torque else []) \
        + list(runtime_arguments(desc))
    forces = _emit_torsional_forces(w, desc)
    if torque:
        w(f"Q0 += {_emit_sun_torque(w, torque, 'q0')}")
    w("return (" + ", ".join(forces) + ",)")
    return _assemble(tables, [(name, args, w.lines)])


def _emit_torsional_forces(w: _Writer, desc: dict, per_mesh: list | None = None) -> list[str]:
    """Write the torsional stage's generalized mesh forces Q_j = −Σ F ∂δ/∂q_j [N·m] from q0.., v0.. and the
    reference speeds Os, Oc, Op, Or; returns the m names (coordinate order). ``per_mesh`` (a list) receives,
    planet by planet, the names of (δ_sp − e, δ_rp − e, their rates, k_sp, k_rp, F_sp, F_rp)."""
    n = int(desc["planets"])
    m = _torsional_size(desc)
    ring = bool(desc.get("ring_turns"))
    rbs, rbp, rbr = (float(r) for r in desc["rb"])
    zr = float(desc.get("phase", {}).get("teeth_ring", desc["teeth"][2])) / _TWO_PI
    # the reference speeds are arguments (they change with the load; see runtime_arguments)
    ref_s, ref_c, ref_p, ref_r = "Os", "Oc", "Op", "Or"
    ir = 2 + n
    qr, vr = (f"q{ir}", f"v{ir}") if ring else ("0.0", "0.0")
    # mesh phase φ = Z_r (θ_c − θ_r)/2π of the absolute angles, from the deviations plus the rigid motion's part
    w(f"phi = {_lit(zr)} * (q1 - {qr} + (Oc - Or) * t)")
    ks = _emit_stiffnesses(w, desc, "phi")
    meshes = desc["meshes"]
    need_te_mod = any(_has_te_modifiers(mesh) for mesh in meshes)
    if need_te_mod:
        w(f"phid = {_lit(zr)} * (v1 - {vr} + (Oc - Or))")
    absolute = {}

    def ab(qname: str, ref: str, kind: str) -> str:
        key = (qname, kind)
        if key not in absolute:
            nm = f"A{qname}" if kind == "q" else f"W{qname}"
            w(f"{nm} = {qname} + {ref} * t" if kind == "q" else f"{nm} = {qname} + {ref}")
            absolute[key] = nm
        return absolute[key]

    # the TE needs absolute angles; emitted only when some amplitude is non-zero
    te_list = None
    te = desc["te"]
    if any(float(a) != 0.0 for a in te["amplitudes"]):
        te_list = _emit_te_base(
            w, desc, lambda i: (ab(f"q{2 + i}", ref_p, "q"), ab(f"v{2 + i}", ref_p, "v")),
            (ab("q0", ref_s, "q"), ab("v0", ref_s, "v")), (ab("q1", ref_c, "q"), ab("v1", ref_c, "v")),
            (ab(qr, ref_r, "q") if ring else "Or * t", ab(vr, ref_r, "v") if ring else "Or"))
    w("t_sun = 0.0")
    w("t_car = 0.0")
    w("t_ring = 0.0")
    for i in range(n):
        qp, vp = f"q{2 + i}", f"v{2 + i}"
        w(f"rel = {qp} - q1")
        w(f"relv = {vp} - v1")
        w(f"dsp = {_lit(rbs)} * (q1 - q0) - {_lit(rbp)} * rel")
        w(f"drp = {_lit(rbr)} * (q1 - {qr}) + {_lit(rbp)} * rel")
        w(f"vsp = {_lit(rbs)} * (v1 - v0) - {_lit(rbp)} * relv")
        w(f"vrp = {_lit(rbr)} * (v1 - {vr}) + {_lit(rbp)} * relv")
        _emit_planet_te(w, meshes, i, n, te_list)
        _emit_force_law(w, meshes[i], "fsp", ks[i], "dsp", "vsp")
        _emit_force_law(w, meshes[n + i], "frp", ks[n + i], "drp", "vrp")
        if per_mesh is not None:  # kept before the next planet's lines reuse the names
            for value in ("dsp", "drp", "vsp", "vrp", "fsp", "frp"):
                w(f"h{value}{i} = {value}")
            per_mesh += [f"hdsp{i}", f"hdrp{i}", f"hvsp{i}", f"hvrp{i}", ks[i], ks[n + i], f"hfsp{i}", f"hfrp{i}"]
        # Q_j = −F ∂δ/∂θ_j, as mbs_models.stage._grouped_force_function
        w("t_sun += fsp")
        w(f"t_car -= fsp * {_lit(rbs + rbp)} + frp * {_lit(rbr - rbp)}")
        w("t_ring += frp")
        w(f"Q{2 + i} = (fsp - frp) * {_lit(rbp)}")
    w(f"Q0 = t_sun * {_lit(rbs)}")
    w("Q1 = t_car")
    if ring:
        w(f"Q{ir} = t_ring * {_lit(rbr)}")
    return [f"Q{j}" for j in range(m)]


def torsional_history_source(desc: dict, name: str = "history") -> tuple[str, dict[str, int]]:
    """Source of ``history(t, q.., v.., Os, Oc, Op, Or)`` → every mesh's state at one instant, quantity by
    quantity (δ_sp − e, δ_rp − e [m], their rates [m/s], k_sp, k_rp [N/m], F_sp, F_rp [N]), each of planets
    0 .. N−1: the lines of
    :func:`_emit_torsional_forces` that the run's kernel executes, kept per mesh, for the post-processing's
    mesh histories (:mod:`mbs_models.kernel_history`). Returns (source, arity)."""
    check_description(desc)
    m = _torsional_size(desc)
    tables: list[str] = []
    w = _Writer(tables)
    per_mesh: list[str] = []
    _emit_torsional_forces(w, desc, per_mesh)
    n = int(desc["planets"])
    w("return (" + ", ".join(per_mesh[8 * i + k] for k in range(8) for i in range(n)) + ",)")
    args = ["t"] + [f"q{j}" for j in range(m)] + [f"v{j}" for j in range(m)] + list(runtime_arguments(desc))
    return _assemble(tables, [(name, args, w.lines)]), {name: len(args)}


def _gradients_torsional(desc: dict) -> list[dict[int, float]]:
    """∂δ/∂q of each mesh (sp of planets, then rp), as {coordinate: value}."""
    n = int(desc["planets"])
    rbs, rbp, rbr = (float(r) for r in desc["rb"])
    ring = bool(desc.get("ring_turns"))
    out = []
    for i in range(n):
        out.append({0: -rbs, 1: rbs + rbp, 2 + i: -rbp})
    for i in range(n):
        g = {1: rbr - rbp, 2 + i: rbp}
        if ring:
            g[2 + n] = -rbr
        out.append(g)
    return out


def torsional_jacobian_source(desc: dict, name: str = "jacobian") -> str:
    """Source of ``jacobian(t, q.., f_ode2, f_ode2_t, Oc, Or, J)``, which fills the m×m array J with
    f_ode2·Σ k g gᵀ + f_ode2_t·Σ d g gᵀ (into the caller's array: allocating and returning one costs more than
    the entries, 0.8 µs a call with numba's JIT and 1.8 µs compiled ahead of time)."""
    check_description(desc)
    tables: list[str] = []
    w = _Writer(tables)
    entries = _emit_torsional_stiffness(w, desc)
    w("J[:, :] = 0.0")
    for (a, b), value in entries.items():
        w(f"J[{a}, {b}] = {value}")
    w("return 0.0")
    m = _torsional_size(desc)
    args = ["t"] + [f"q{j}" for j in range(m)] + ["f_ode2", "f_ode2_t", "Oc", "Or", "J"]
    return _assemble(tables, [(name, args, w.lines)])


def _emit_torsional_stiffness(w: _Writer, desc: dict) -> dict[tuple[int, int], str]:
    """Write the mesh stiffnesses at q1 (and the ring's q) and return the non-zero entries {(a, b): expression}
    of f_ode2·Σ k g gᵀ + f_ode2_t·Σ d g gᵀ (the approximations named in the module docstring)."""
    m = _torsional_size(desc)
    n = int(desc["planets"])
    ring = bool(desc.get("ring_turns"))
    zr = float(desc.get("phase", {}).get("teeth_ring", desc["teeth"][2])) / _TWO_PI
    qr = f"q{2 + n}" if ring else "0.0"
    w(f"phi = {_lit(zr)} * (q1 - {qr} + (Oc - Or) * t)")
    ks = _emit_stiffnesses(w, desc, "phi")
    grads = _gradients_torsional(desc)
    # group the meshes by their stiffness variable (in-phase meshes share one): K_ab = Σ_var var Σ g_a g_b
    groups: dict[str, list[int]] = {}
    for j, k in enumerate(ks):
        groups.setdefault(k, []).append(j)
    entries = {}
    for a in range(m):
        for b in range(m):
            terms = []
            for k, members in groups.items():
                s = sum(grads[j].get(a, 0.0) * grads[j].get(b, 0.0) for j in members)
                if s != 0.0:
                    terms.append(f"{k} * {_lit(s)}")
            damp = sum(float(desc["meshes"][j].get("damping", 0.0)) * grads[j].get(a, 0.0) * grads[j].get(b, 0.0)
                       for j in range(2 * n))
            if not terms and damp == 0.0:
                continue
            stiff = "(" + " + ".join(terms) + ")" if terms else "0.0"
            entries[(a, b)] = f"f_ode2 * {stiff} + f_ode2_t * {_lit(damp)}"
    return entries


def planar_force_source(desc: dict, name: str = "force") -> str:
    """Source of the planar fidelity's ``force(t, q.., v..[, ψ..])`` → tuple Q = −Σ F ∂δ/∂q over the nodes
    [sun, carrier, planets, (ring body)] × (x [m], y [m], θ [rad]) (mbs_models.planar, Lin and Parker 1999)."""
    check_description(desc)
    size = _planar_size(desc)
    torque = desc.get("sun_torque")
    tables: list[str] = []
    w = _Writer(tables)
    forces = _emit_planar(w, desc, forces=True, jacobian=False)
    if torque:
        w(f"Q{planar_sun_rotation(desc)} += {_emit_sun_torque(w, torque, f'q{planar_sun_rotation(desc)}')}")
    w("return (" + ", ".join(forces) + ",)")
    args = ["t"] + [f"q{j}" for j in range(size)] + [f"v{j}" for j in range(size)] + (list(_FLUX_ARGS) if torque else []) \
        + list(runtime_arguments(desc))
    return _assemble(tables, [(name, args, w.lines)])


def planar_jacobian_source(desc: dict, name: str = "jacobian") -> str:
    """Source of ``jacobian(t, q.., v.., f_ode2, f_ode2_t, J)``: fills the size×size array J with
    f_ode2·Σ k g gᵀ + f_ode2_t·Σ d g gᵀ over the 2N meshes, g = ∂δ/∂q at the current q (the planar
    deflections' gradients turn with the carrier); left out, as in the torsional Jacobian: dk/dφ·δ, the TE,
    contact loss and the geometric term F ∂g/∂q (F/a against k: about 1e-6 here)."""
    check_description(desc)
    size = _planar_size(desc)
    tables: list[str] = []
    w = _Writer(tables)
    w("J[:, :] = 0.0")
    _emit_planar(w, desc, forces=False, jacobian=True)
    w("return 0.0")
    args = ["t"] + [f"q{j}" for j in range(size)] + [f"v{j}" for j in range(size)] + ["f_ode2", "f_ode2_t"] \
        + list(runtime_arguments(desc)) + ["J"]
    return _assemble(tables, [(name, args, w.lines)])


def _planar_size(desc: dict) -> int:
    if desc.get("layout"):  # minimal coordinates (mbs_models.kernel_planar_minimal)
        return minimal_size(desc)
    n = int(desc["planets"])
    return 3 * (3 + n) if desc.get("ring_body", desc.get("ring_turns")) else 3 * (2 + n)


def planar_sun_rotation(desc: dict) -> int:
    """The index of the sun's rotation among a planar stage's coordinates: 2 after x, y; 0 in a minimal layout
    whose sun does not translate."""
    if desc.get("layout"):
        return minimal_indices(desc)["sun"]["th"]
    return 2


def _emit_planar(w: _Writer, desc: dict, forces: bool = True, jacobian: bool = False) -> list[str]:
    """Write the planar stage's mesh forces Q0.. (``forces``) and/or the accumulation of its mesh stiffness and
    damping into J (``jacobian``: J[a, b] += (f_ode2 k + f_ode2_t d) g_a g_b, J zeroed by the caller) from
    q0.., v0..; returns the Q names."""
    if desc.get("layout"):  # minimal coordinates: carrier and planets rotate only
        return emit_planar_minimal(w, desc, forces, jacobian)
    n = int(desc["planets"])
    ring_body = bool(desc.get("ring_body", desc.get("ring_turns")))
    size = 3 * (3 + n) if ring_body else 3 * (2 + n)
    rbs, rbp, rbr = (float(r) for r in desc["rb"])
    a = float(desc["centre_distance"])
    alpha_sp, alpha_rp = (float(x) for x in desc["alpha"])
    ca_s, sa_s, ca_r, sa_r = math.cos(alpha_sp), math.sin(alpha_sp), math.cos(alpha_rp), math.sin(alpha_rp)
    zr = float(desc.get("phase", {}).get("teeth_ring", desc["teeth"][2])) / _TWO_PI
    psi = [float(p) for p in desc["psi"]]
    meshes = desc["meshes"]
    ir = 3 * (2 + n)
    xr, yr, thr = (f"q{ir}", f"q{ir + 1}", f"q{ir + 2}") if ring_body else ("0.0", "0.0", "0.0")
    vxr, vyr, wr = (f"v{ir}", f"v{ir + 1}", f"v{ir + 2}") if ring_body else ("0.0", "0.0", "0.0")
    w(f"phi = {_lit(zr)} * (q5 - {thr})")
    ks = _emit_stiffnesses(w, desc, "phi")
    if forces and any(_has_te_modifiers(mesh) for mesh in meshes):
        w(f"phid = {_lit(zr)} * (v5 - {wr})")
    te_list = _emit_te_base(w, desc, lambda i: (f"q{6 + 3 * i + 2}", f"v{6 + 3 * i + 2}"), ("q2", "v2"),
                            ("q5", "v5"), (thr, wr)) if forces else None
    if forces:
        for j in range(size):
            w(f"Q{j} = 0.0")
    for i in range(n):
        p = 6 + 3 * i
        xp, yp, thp = f"q{p}", f"q{p + 1}", f"q{p + 2}"
        vxp, vyp, wp = f"v{p}", f"v{p + 1}", f"v{p + 2}"
        # kinematics.planar_mesh_deflections, constants bound
        w(f"cp = cos(q5 + {_lit(psi[i])})")
        w(f"sp = sin(q5 + {_lit(psi[i])})")
        w(f"px = {_lit(a * math.cos(psi[i]))} + {xp}")
        w(f"py = {_lit(a * math.sin(psi[i]))} + {yp}")
        w(f"zeta = cp * px + sp * py - {_lit(a)}")
        w("eta = -sp * px + cp * py")
        w(f"cs = cp * {_lit(ca_s)} + sp * {_lit(sa_s)}")
        w(f"ss = sp * {_lit(ca_s)} - cp * {_lit(sa_s)}")
        w(f"cr = cp * {_lit(ca_r)} - sp * {_lit(sa_r)}")
        w(f"sr = sp * {_lit(ca_r)} + cp * {_lit(sa_r)}")
        w(f"rel = {thp} - q5")
        if jacobian:
            coords_sp = [0, 1, 2, 5, p, p + 1, p + 2]
            coords_rp = [5, p, p + 1, p + 2] + ([ir, ir + 1, ir + 2] if ring_body else [])
        w(f"dsp = {_lit(rbs)} * (q5 - q2) - {_lit(rbp)} * rel + q0 * ss - q1 * cs + zeta * {_lit(sa_s)} + eta * {_lit(ca_s)}")
        w(f"drp = {_lit(rbr)} * (q5 - {thr}) + {_lit(rbp)} * rel + {xr} * sr - {yr} * cr - zeta * {_lit(sa_r)} + eta * {_lit(ca_r)}")
        gs = ["ss", "-cs", _lit(-rbs),
              f"({_lit(rbs + rbp)} + q0 * cs + q1 * ss + eta * {_lit(sa_s)} - (zeta + {_lit(a)}) * {_lit(ca_s)})",
              f"({_lit(sa_s)} * cp - {_lit(ca_s)} * sp)", f"({_lit(sa_s)} * sp + {_lit(ca_s)} * cp)", _lit(-rbp)]
        gr = [f"({_lit(rbr - rbp)} + {xr} * cr + {yr} * sr - eta * {_lit(sa_r)} - (zeta + {_lit(a)}) * {_lit(ca_r)})",
              f"({_lit(-sa_r)} * cp - {_lit(ca_r)} * sp)", f"({_lit(-sa_r)} * sp + {_lit(ca_r)} * cp)", _lit(rbp),
              "sr", "-cr", _lit(-rbr)]
        for k, g in enumerate(gs):
            w(f"gs{k} = {g}")
        for k, g in enumerate(gr):
            w(f"gr{k} = {g}")
        if jacobian:
            for mesh, coords, g, k in ((meshes[i], coords_sp, "gs", ks[i]), (meshes[n + i], coords_rp, "gr", ks[n + i])):
                w(f"c{g} = f_ode2 * {k} + f_ode2_t * {_lit(float(mesh.get('damping', 0.0)))}")
                for ia, ca in enumerate(coords):
                    w(f"c{g}a = c{g} * {g}{ia}")
                    for ib, cb in enumerate(coords):
                        w(f"J[{ca}, {cb}] += c{g}a * {g}{ib}")
        if not forces:
            continue
        rates_sp = ["v0", "v1", "v2", "v5", vxp, vyp, wp]
        rates_rp = ["v5", vxp, vyp, wp, vxr, vyr, wr]
        w("vsp = " + " + ".join(f"gs{k} * {r}" for k, r in enumerate(rates_sp)))
        w("vrp = " + " + ".join(f"gr{k} * {r}" for k, r in enumerate(rates_rp)))
        _emit_planet_te(w, meshes, i, n, te_list)
        _emit_force_law(w, meshes[i], "fsp", ks[i], "dsp", "vsp")
        _emit_force_law(w, meshes[n + i], "frp", ks[n + i], "drp", "vrp")
        w("Q0 -= fsp * gs0")
        w("Q1 -= fsp * gs1")
        w("Q2 -= fsp * gs2")
        w("Q5 -= fsp * gs3 + frp * gr0")
        w(f"Q{p} -= fsp * gs4 + frp * gr1")
        w(f"Q{p + 1} -= fsp * gs5 + frp * gr2")
        w(f"Q{p + 2} -= fsp * gs6 + frp * gr3")
        if ring_body:
            w(f"Q{ir} -= frp * gr4")
            w(f"Q{ir + 1} -= frp * gr5")
            w(f"Q{ir + 2} -= frp * gr6")
    emit_planar_bearings(w, desc, forces, jacobian)
    return [f"Q{j}" for j in range(size)]


def stage_source(desc: dict) -> tuple[str, dict[str, int]]:
    """The whole kernel module of a description: (source, {function name: number of float arguments})."""
    check_description(desc)
    if desc["fidelity"] == "torsional":
        force = torsional_force_source(desc, "force")
        jac = torsional_jacobian_source(desc, "jacobian")
        src = _merge(force, jac)
        m = _torsional_size(desc)
        return src, {"force": 1 + 2 * m + (6 if desc.get("sun_torque") else 0) + len(runtime_arguments(desc)),
                     "jacobian": (5 + m, (2,))}
    force = planar_force_source(desc, "force")
    size = _planar_size(desc)
    runtime = len(runtime_arguments(desc))
    if desc.get("sun_torque"):  # the fused torque reads ψ as arguments: no analytic Jacobian for that form
        return force, {"force": 1 + 2 * size + 6 + runtime}
    return _merge(force, planar_jacobian_source(desc, "jacobian")), {"force": 1 + 2 * size + runtime,
                                                                     "jacobian": (3 + 2 * size + runtime, (2,))}


def flux_form_layout(desc: dict, own_rotor: bool = False) -> dict[str, int]:
    """Coordinates of the flux form's connector: the stage's (``stage_size``), then the generator rotor's own
    coordinate if it is not a stage member (``own_rotor``), then the six flux coordinates whose velocities
    are the fluxes ψ [Wb]; ``rotor`` is the index T_em acts on (the sun's rotation unless ``own_rotor``).
    ``desc["fidelity"] == 'none'``: the machine alone, [rotor, six fluxes] (:func:`machine_description`)."""
    if desc["fidelity"] == "none":
        return {"stage_size": 0, "rotor": 0, "fluxes": 1, "size": 7}
    m = _torsional_size(desc) if desc["fidelity"] == "torsional" else _planar_size(desc)
    rotor = m if own_rotor else (0 if desc["fidelity"] == "torsional" else planar_sun_rotation(desc))
    fluxes = m + (1 if own_rotor else 0)
    return {"stage_size": m, "rotor": rotor, "fluxes": fluxes, "size": fluxes + 6}


def flux_form_source(desc: dict, own_rotor: bool = False, trapezoid: bool = False
                     ) -> tuple[str, dict[str, tuple[int, tuple[int, ...]]]]:
    """The flux form's kernels: the stage's meshes, T_em and the machine's flux equations in one connector
    whose last six coordinates z carry the fluxes as velocities (ż = ψ, mass matrix 1 on them), so that Exudyn
    integrates dψ/dt = v − R L(θ)⁻¹ψ (eq. (6)) as the accelerations of z in the same Newton iteration as the
    bodies, with a full analytic Jacobian (docs/model.md section 12):

    * ``force(t, q.., v.., *runtime, vr)`` → the M generalized forces: the meshes' (:func:`_emit_torsional_forces`
      or :func:`_emit_planar`), T_em [N·m] on the rotor coordinate and dψ/dt [V] on the flux coordinates;
      ``vr`` is the array of the three rotor voltages [V] (read at every call: a converter writes into it);
    * ``jacobian(t, q.., v.., f_ode2, f_ode2_t, *runtime, vr, J)`` fills the M×M array J with the meshes' part,
      −f_ode2 P ∂T/∂θ and −f_ode2_t ∂T/∂ψ on the rotor's row, f_ode2 P ∂(R i)/∂θ and f_ode2_t A(θ) on the flux
      rows (A = R L(θ)⁻¹).

    ``trapezoid``: both take one more array after ``vr``, the state of :mod:`mbs_models.flux_trapezoid`, and the
    flux rows return that module's g (the rates turned so that the damped generalized-α integrates ψ by the
    trapezoidal rule), their Jacobian rows scaled by its c.

    The machine's formulas are written by the description's ``sun_torque["source"]``
    (:class:`electrical.machine_kernel.MachineSource`). Returns (source, arity for
    :func:`mbs_models.kernel_cache.load_source`); :func:`flux_form_layout` gives the coordinates."""
    alone = isinstance(desc, dict) and desc.get("fidelity") == "none"
    if not alone:
        check_description(desc)
    torque = desc.get("sun_torque")
    if not torque:
        raise ParameterError("description.sun_torque", None, "the flux form needs the machine's description")
    machine = _machine(torque, fluxes=True)
    layout = flux_form_layout(desc, own_rotor)
    size, r, f = layout["size"], layout["rotor"], layout["fluxes"]
    torsional = desc["fidelity"] == "torsional"
    runtime = list(runtime_arguments(desc))
    fluxes = tuple(f"v{f + k}" for k in range(6))
    tables: list[str] = []
    w = _Writer(tables)
    forces = [] if alone else _emit_torsional_forces(w, desc) if torsional else _emit_planar(w, desc, forces=True)
    forces += ["0.0"] * (size - len(forces))
    torque_name = machine.emit_torque(w, f"q{r}", fluxes)
    w(f"Qr = {forces[r]} + {torque_name}")
    forces[r] = "Qr"
    forces[f:f + 6] = machine.emit_flux_rates(w, fluxes, "vr")
    if trapezoid:
        forces[f:f + 6] = _flux_trapezoid.emit_flux_rows(w, forces[f:f + 6], "H")
    w("return (" + ", ".join(forces) + ",)")
    state = [f"q{j}" for j in range(size)] + [f"v{j}" for j in range(size)]
    arrays = ["vr", "H"] if trapezoid else ["vr"]
    force = _assemble(tables, [("force", ["t"] + state + runtime + arrays, w.lines)])

    tables = []
    w = _Writer(tables)
    w("J[:, :] = 0.0")
    if torsional:
        for (a, b), value in _emit_torsional_stiffness(w, desc).items():
            w(f"J[{a}, {b}] = {value}")
    elif not alone:
        _emit_planar(w, desc, forces=False, jacobian=True)
    machine.emit_angle(w, f"q{r}")
    machine.emit_clarke(w, fluxes)
    dt_dth, dt_dpsi, d_ri, a_entries = machine.emit_jacobian_parts(w)
    p = _lit(machine.pole_pairs)
    rows = _flux_trapezoid.emit_jacobian_scale(w, "H") + " * " if trapezoid else ""
    w(f"J[{r}, {r}] -= f_ode2 * {p} * {dt_dth}")
    for k in range(6):
        w(f"J[{r}, {f + k}] = -f_ode2_t * {dt_dpsi[k]}")
        w(f"J[{f + k}, {r}] = {rows}f_ode2 * {p} * {d_ri[k]}")
    for (k, j), value in a_entries.items():
        w(f"J[{f + k}, {f + j}] = {rows}f_ode2_t * {value}")
    w("return 0.0")
    jac = _assemble(tables, [("jacobian", ["t"] + state + ["f_ode2", "f_ode2_t"] + runtime + arrays + ["J"], w.lines)])
    vectors = (1, 1) if trapezoid else (1,)
    return _merge(force, jac), {"force": (1 + 2 * size + len(runtime), vectors),
                                "jacobian": (3 + 2 * size + len(runtime), vectors + (2,))}


def machine_description(machine: dict) -> dict:
    """The description of the machine alone for :func:`flux_form_source`: a connector over [the rotor's
    coordinate, six flux coordinates] that carries T_em and the flux equations by itself (a generator rotor
    that is no stage member, e.g. behind an output shaft)."""
    return {"fidelity": "none", "sun_torque": machine}


# the parallel pair's kernels (mbs_models.kernel_parallel) and the loaded kernels' Exudyn user functions
from .kernel_parallel import check_parallel_description, parallel_runtime_arguments, parallel_source  # noqa: E402,F401
from .kernel_functions import (FluxFormKernels, PairKernels, StageKernels, StepHookStopped,  # noqa: E402,F401
                               exudyn_flux_form_functions, exudyn_force_function, exudyn_jacobian_function,
                               exudyn_pair_functions)


def compile_kernels(desc: dict, backend: str = "numba") -> StageKernels:
    """Generate the kernels of ``desc`` and load them with ``backend`` ('numba' or 'python'), once per process
    and source (:func:`mbs_models.kernel_cache.load_source`)."""
    if backend not in BACKENDS:
        raise ParameterError("kernels", backend, "must be 'numba' or 'python'")
    source, arity = stage_source(desc)
    functions, path = load_source(source, arity, backend)
    runtime = runtime_arguments(desc)
    size = _torsional_size(desc) if desc["fidelity"] == "torsional" else _planar_size(desc)
    return StageKernels(backend=backend, source=source, force=functions["force"],
                        jacobian=functions.get("jacobian"), size=size, sun_torque=bool(desc.get("sun_torque")),
                        path=path, force_arguments=tuple(runtime.values()),
                        jacobian_arguments=(runtime.get("Oc", 0.0), runtime.get("Or", 0.0)))


def compile_parallel(desc: dict, backend: str = "numba") -> PairKernels:
    """Generate and load a parallel pair's kernels (:func:`parallel_source`)."""
    if backend not in BACKENDS:
        raise ParameterError("kernels", backend, "must be 'numba' or 'python'")
    source, arity = parallel_source(desc)
    functions, path = load_source(source, arity, backend)
    return PairKernels(backend=backend, source=source, force=functions["force"], jacobian=functions["jacobian"],
                       size=6 if desc["fidelity"] == "planar" else 2,
                       arguments=tuple(parallel_runtime_arguments(desc).values()), path=path)


def compile_flux_form(desc: dict, backend: str = "numba", own_rotor: bool = False,
                      trapezoid: bool = False) -> FluxFormKernels:
    """Generate and load (:func:`mbs_models.kernel_cache.load_source`) the flux form's kernels of ``desc``
    (``trapezoid``: :func:`flux_form_source`'s)."""
    if backend not in BACKENDS:
        raise ParameterError("kernels", backend, "must be 'numba' or 'python'")
    source, arity = flux_form_source(desc, own_rotor, trapezoid)
    functions, path = load_source(source, arity, backend)
    return FluxFormKernels(backend=backend, source=source, force=functions["force"], jacobian=functions["jacobian"],
                           layout=flux_form_layout(desc, own_rotor), arguments=tuple(runtime_arguments(desc).values()),
                           path=path)
