"""The planetary stage's plain functions (no Exudyn): its scalar mesh law as the solver's user functions call it,
the grouped, per-mesh and sensor user functions and their analytic Jacobian, the start's static state, and the
generated-kernel path (:mod:`mbs_models.kernels`) of the same law (docs/model.md section 3).

The user functions have Exudyn's signatures (``forceUserFunction(mbs, t, itemNumber, q, q_t)``, ...) but use
nothing of Exudyn but the ``mbs`` they are handed; the builders of :mod:`mbs_models.stage` and
:mod:`mbs_models.planar` attach them.
"""
from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any, Callable

import numpy as np

from . import mesh as _mesh
from .kinematics import (StageMeshLaw, mesh_deflections, planet_speed_absolute, static_mesh_force,
                         sun_speed_from_carrier)
from .mesh_law import scalar_mesh_force
from .parameters import GearboxParameters
from .stage_items import PlanetaryStageItems
from .validation import ParameterError


@dataclass(frozen=True)
class PlanetMeshFunctions:
    """The scalar (float-only) mesh law of a stage as the solver uses it (docs/model.md section 3): built once
    from a :class:`StageMeshLaw` by :func:`planet_mesh_functions`, shared by both fidelities' connectors, the
    sensors and the scipy benchmark.

    k_sp[i], k_rp[i] : stiffness closures k(x) [N/m] of planet i's meshes at x = φ − γ [cycles] (faults included)
    shared : True when one k_sp(x − γ_sp,0) and one k_rp(x − γ_rp,0) serve every planet (healthy, in phase)
    finish : ``finish(i, δ_sp, δ̇_sp, δ_rp, δ̇_rp, te17, k_sp, k_rp, x_sp, x_rp, ẋ)`` → (δ_sp, F_sp, δ_rp, F_rp)
        [m, N]: takes the geometric deflections and rates of planet i (torsional or planar form, no TE),
        subtracts eq. (17)'s transmission error ``te17`` = (e_sp, e_rp, ė_sp, ė_rp) (or None) and the
        modifiers' TE at the mesh phases x (rate ẋ = dφ/dt [cycles/s]), and applies F = k δ + d δ̇ with the
        mesh's contact law
    state : the torsional convenience ``state(i, θ_s, θ_c, θ_i, θ_r, ω_s, ω_c, ω_i, ω_r, k_sp, k_rp, r_s, r_c,
        r_p, r_r, te17=None)`` → (δ_sp, F_sp, δ_rp, F_rp): deviations θ, ω from the reference motion, whose
        angles r = Ω t and speeds enter the TE (17) and the mesh phase
    """

    k_sp: tuple[Callable[[float], float], ...]
    k_rp: tuple[Callable[[float], float], ...]
    shared: bool
    finish: Callable[..., tuple[float, float, float, float]]
    state: Callable[..., tuple[float, float, float, float]]


def planet_mesh_functions(law: StageMeshLaw, reference_speeds: tuple[float, float, float, float] = (0.0,) * 4
                          ) -> PlanetMeshFunctions:
    """The scalar mesh law of every planet, as used inside the solver (docs/model.md section 3); see
    :class:`PlanetMeshFunctions`. Floats only: it runs ~1e6 times per run.

    With a reference motion (see ``reference_motion`` of :func:`add_planetary_stage`) θ, ω are the deviations
    from the rigid motion Ω t, r_* = Ω_* t its angles and ``reference_speeds`` = (Ω_s, Ω_c, Ω_p, Ω_r) its
    speeds: the deflection is computed from the deviations (the rigid motion has none), the TE (17) from the
    absolute angles θ + r. Without, r = Ω = 0.
    """
    k_sp = tuple(m.scalar_stiffness() for m in law.meshes_sp)
    k_rp = tuple(m.scalar_stiffness() for m in law.meshes_rp)
    te_sp = tuple(m.scalar_te() for m in law.meshes_sp)
    te_rp = tuple(m.scalar_te() for m in law.meshes_rp)
    force_sp = tuple(scalar_mesh_force(m.damping, m.contact_law) for m in law.meshes_sp)
    force_rp = tuple(scalar_mesh_force(m.damping, m.contact_law) for m in law.meshes_rp)
    rbs, rbp, rbr = law.rb_sun, law.rb_planet, law.rb_ring
    psi = law.planet_angles
    amps, phases, form = law.te_amplitudes, law.te_phases, law.te_form
    with_te = any(a != 0.0 for a in amps)
    te, cos, sin = _mesh.transmission_errors, math.cos, math.sin
    deflections = mesh_deflections
    ref_s, ref_c, ref_p, ref_r = (float(x) for x in reference_speeds)
    zr = law.teeth_ring / (2.0 * math.pi)
    g_sp, g_rp = law.gamma_sp, law.gamma_rp

    def finish(i: int, d_sp: float, v_sp: float, d_rp: float, v_rp: float, te17, ksp: float, krp: float,
               x_sp: float, x_rp: float, x_rate: float) -> tuple[float, float, float, float]:
        if te17 is not None:
            e_sp, e_rp, ed_sp, ed_rp = te17
            d_sp -= e_sp
            d_rp -= e_rp
            v_sp -= ed_sp
            v_rp -= ed_rp
        extra = te_sp[i]
        if extra is not None:
            e, slope = extra(x_sp)
            d_sp -= e
            v_sp -= slope * x_rate
        extra = te_rp[i]
        if extra is not None:
            e, slope = extra(x_rp)
            d_rp -= e
            v_rp -= slope * x_rate
        return d_sp, force_sp[i](ksp, d_sp, v_sp), d_rp, force_rp[i](krp, d_rp, v_rp)

    def state(i: int, ths: float, thc: float, thp: float, thr: float, ws: float, wc: float, wp: float,
              wr: float, ksp: float, krp: float, rs: float = 0.0, rc: float = 0.0, rp: float = 0.0,
              rr: float = 0.0, te_values: tuple | None = None) -> tuple[float, float, float, float]:
        d_sp, d_rp = deflections(rbs, rbp, rbr, ths, thc, thp, thr)
        v_sp, v_rp = deflections(rbs, rbp, rbr, ws, wc, wp, wr)
        if with_te and te_values is None:
            te_values = te(form, amps, phases, ths + rs, thc + rc, thp + rp, psi[i], thr + rr,
                           ws + ref_s, wc + ref_c, wp + ref_p, wr + ref_r, cos, sin)
        phi = zr * (thc + rc - thr - rr)
        return finish(i, d_sp, v_sp, d_rp, v_rp, te_values if with_te else None, ksp, krp, phi - g_sp[i],
                      phi - g_rp[i], zr * (wc + ref_c - wr - ref_r))

    return PlanetMeshFunctions(k_sp, k_rp, law.in_phase, finish, state)


def all_transmission_errors(law: StageMeshLaw):
    """Float-only TE (17) of all planets at once, for the grouped connector; same values as
    :func:`mbs_models.mesh.transmission_errors` (tested), fewer trig calls: in the 'paper' form the sun and
    ring terms are common to all planets, in the 'kinematic' form they follow from one cos/sin pair and the
    planets' cos ψ, sin ψ by angle addition. Returns None when all amplitudes are zero.

    te(θ_s, θ_c, θ_planets, θ_r, ω_s, ω_c, ω_planets, ω_r) → [(e_sp, e_rp, ė_sp, ė_rp) per planet], absolute
    angles [rad] and speeds [rad/s].
    """
    e_s, e_p, e_r = law.te_amplitudes
    if e_s == 0.0 and e_p == 0.0 and e_r == 0.0:
        return None
    f_s, f_p, f_r = law.te_phases
    cos, sin = math.cos, math.sin
    cpsi = tuple(math.cos(p) for p in law.planet_angles)
    spsi = tuple(math.sin(p) for p in law.planet_angles)
    kinematic = law.te_form == "kinematic"
    planets = range(law.number_of_planets)

    def te(ths, thc, thps, thr, ws, wc, wps, wr):
        if kinematic:
            a_s, a_r, w_s, w_r = ths - thc - f_s, thr - thc - f_r, ws - wc, wr - wc
            cs, ss, cr, sr = cos(a_s), sin(a_s), cos(a_r), sin(a_r)
            out = []
            for i in planets:
                a_p = thps[i] - thc - f_p
                planet, planet_rate = e_p * cos(a_p), -e_p * sin(a_p) * (wps[i] - wc)
                c_i, s_i = cpsi[i], spsi[i]  # cos/sin(a − ψ_i) = c cψ + s sψ, s cψ − c sψ
                sun_c, sun_s = cs * c_i + ss * s_i, ss * c_i - cs * s_i
                ring_c, ring_s = cr * c_i + sr * s_i, sr * c_i - cr * s_i
                out.append((planet + e_s * sun_c, planet + e_r * ring_c,
                            planet_rate - e_s * sun_s * w_s, planet_rate - e_r * ring_s * w_r))
            return out
        a_s, a_r = ths - f_s, thr - f_r
        sun, sun_rate = e_s * cos(a_s), -e_s * sin(a_s) * ws
        ring, ring_rate = e_r * cos(a_r), -e_r * sin(a_r) * wr
        out = []
        for i in planets:
            a_p = thps[i] - f_p
            planet, planet_rate = e_p * cos(a_p), -e_p * sin(a_p) * wps[i]
            out.append((planet + sun, planet + ring, planet_rate + sun_rate, planet_rate + ring_rate))
        return out
    return te


def _grouped_force_function(law: StageMeshLaw, ring_turns: bool, reference_speeds=(0.0,) * 4,
                            sun_torque: Callable[[float, float], float] | None = None):
    """One user function for all 2N meshes: generalized forces on [sun, carrier, planets, (ring)];
    plus ``sun_torque(t, q_sun)`` [N·m] on the sun if given (see :func:`add_sun_torque`)."""
    fns = planet_mesh_functions(law, reference_speeds)
    k_sp, k_rp, finish, shared = fns.k_sp, fns.k_rp, fns.finish, fns.shared
    ref_s, ref_c, ref_p, ref_r = reference_speeds
    ref_cr = ref_c - ref_r
    n = law.number_of_planets
    rbs, rbp, rbr = law.rb_sun, law.rb_planet, law.rb_ring
    arm_sp, arm_rp = rbs + rbp, rbr - rbp  # ∂δ/∂θ_c of each mesh
    zr = law.teeth_ring / (2.0 * math.pi)
    g_sp, g_rp = law.gamma_sp, law.gamma_rp
    k_sp0, k_rp0, g_sp0, g_rp0 = k_sp[0], k_rp[0], g_sp[0], g_rp[0]
    i_ring = 2 + n
    size = 3 + n if ring_turns else 2 + n
    planets = tuple(range(n))
    te_all = all_transmission_errors(law)
    no_te = (None,) * n

    def force(mbs, t, item, q, q_t):
        ths, thc = q[0], q[1]
        ws, wc = q_t[0], q_t[1]
        if ring_turns:
            thr, wr = q[i_ring], q_t[i_ring]
        else:
            thr = wr = 0.0
        phi = zr * (thc - thr + ref_cr * t)  # the stage's one mesh phase (docs/model.md section 3)
        phi_rate = zr * (wc - wr + ref_cr)
        if shared:
            ksp = k_sp0(phi - g_sp0)
            krp = k_rp0(phi - g_rp0)
        if te_all is not None:
            rp = ref_p * t
            tes = te_all(ths + ref_s * t, thc + ref_c * t, [q[2 + i] + rp for i in planets], thr + ref_r * t,
                         ws + ref_s, wc + ref_c, [q_t[2 + i] + ref_p for i in planets], wr + ref_r)
        else:
            tes = no_te
        out = [0.0] * size
        t_sun = t_car = t_ring = 0.0
        d_sc, v_sc = rbs * (thc - ths), rbs * (wc - ws)
        d_cr, v_cr = rbr * (thc - thr), rbr * (wc - wr)
        for i in planets:
            x_sp, x_rp = phi - g_sp[i], phi - g_rp[i]
            if not shared:
                ksp = k_sp[i](x_sp)
                krp = k_rp[i](x_rp)
            # mesh_deflections, written out: δ_sp = rb_s(θ_c − θ_s) − rb_p(θ_i − θ_c), δ_rp = rb_r(θ_c − θ_r) + rb_p(θ_i − θ_c)
            rel, rel_t = rbp * (q[2 + i] - thc), rbp * (q_t[2 + i] - wc)
            _, f_sp, _, f_rp = finish(i, d_sc - rel, v_sc - rel_t, d_cr + rel, v_cr + rel_t, tes[i], ksp, krp,
                                      x_sp, x_rp, phi_rate)
            # Q_j = −F ∂δ/∂θ_j: the force acts on each member through its base radius (docs/model.md 3)
            t_sun += f_sp
            t_car -= f_sp * arm_sp + f_rp * arm_rp
            t_ring += f_rp
            out[2 + i] = (f_sp - f_rp) * rbp
        out[0] = t_sun * rbs
        out[1] = t_car
        if ring_turns:
            out[i_ring] = t_ring * rbr
        return out

    if sun_torque is None:
        return force

    def force_and_sun_torque(mbs, t, item, q, q_t):
        out = force(mbs, t, item, q, q_t)
        out[0] += sun_torque(t, q[0])
        return out
    return force_and_sun_torque


def _grouped_jacobian_function(law: StageMeshLaw, ring_turns: bool, reference_speeds=(0.0,) * 4):
    """Analytic Jacobian of :func:`_grouped_force_function` for ObjectGenericODE2's jacobianUserFunction:
    fODE2·K(t, q) + fODE2_t·D, K = Σ k(φ) g gᵀ and D = Σ d g gᵀ over the 2N meshes, g = ∂δ/∂q of each mesh
    (the left-hand side's derivative, i.e. minus that of the generalized forces).

    Why: Exudyn otherwise differentiates the force function numerically, about ten Python calls per
    Jacobian, so a Jacobian per step costs more than the modified-Newton iterations it saves; this costs
    one call. It omits the terms of dk/dφ·δ (a few per cent of k at the static deflection), of the
    transmission error and of contact loss (it assumes the teeth touch), and of a torque added with
    :func:`add_sun_torque`: these change how fast Newton converges, not what it converges to.
    """
    fns = planet_mesh_functions(law, reference_speeds)
    k_sp, k_rp = fns.k_sp, fns.k_rp
    n = law.number_of_planets
    size = 3 + n if ring_turns else 2 + n
    g_sp, g_rp = [], []
    for i in range(n):
        # ∂δ/∂q of planet i's meshes: the deflection function is linear, so it gives them from unit vectors
        unit = np.eye(size)
        grad_sp, grad_rp = mesh_deflections(law.rb_sun, law.rb_planet, law.rb_ring, unit[0], unit[1], unit[2 + i],
                                            unit[2 + n] if ring_turns else 0.0)
        g_sp.append(np.outer(grad_sp, grad_sp))
        g_rp.append(np.outer(grad_rp, grad_rp))
    sum_sp, sum_rp = sum(g_sp), sum(g_rp)
    damping = sum(m.damping * g for m, g in zip(law.meshes_sp, g_sp)) + \
        sum(m.damping * g for m, g in zip(law.meshes_rp, g_rp))
    _, ref_c, _, ref_r = reference_speeds
    ref_cr = ref_c - ref_r
    zr = law.teeth_ring / (2.0 * math.pi)
    gam_sp, gam_rp = law.gamma_sp, law.gamma_rp
    shared = fns.shared
    i_ring = 2 + n
    planets = tuple(range(n))

    def jacobian(mbs, t, item, q, q_t, f_ode2, f_ode2_t):
        thr = q[i_ring] if ring_turns else 0.0
        phi = zr * (q[1] - thr + ref_cr * t)
        if shared:
            stiffness = k_sp[0](phi - gam_sp[0]) * sum_sp + k_rp[0](phi - gam_rp[0]) * sum_rp
        else:
            stiffness = sum(k_sp[i](phi - gam_sp[i]) * g_sp[i] + k_rp[i](phi - gam_rp[i]) * g_rp[i] for i in planets)
        return f_ode2 * stiffness + f_ode2_t * damping
    return jacobian



def _per_mesh_force_function(law: StageMeshLaw, i: int, kind: str, ring_turns: bool, reference_speeds=(0.0,) * 4):
    """User function of one mesh. Nodes: sp → [sun, carrier, planet_i, (ring)]; rp → [carrier, planet_i,
    (ring)]. The ring's angle enters the sun mesh only through the stage's mesh phase φ = Z_r(θ_c − θ_r)/2π."""
    fns = planet_mesh_functions(law, reference_speeds)
    state = fns.state
    ref_s, ref_c, ref_p, ref_r = reference_speeds
    rbs, rbp, rbr = law.rb_sun, law.rb_planet, law.rb_ring
    zr = law.teeth_ring / (2.0 * math.pi)
    g_sp, g_rp = law.gamma_sp[i], law.gamma_rp[i]
    k_sp, k_rp = fns.k_sp[i], fns.k_rp[i]
    if kind == "sp":
        def force_sp(mbs, t, item, q, q_t):
            ths, thc, thp = q[0], q[1], q[2]
            thr, wr = (q[3], q_t[3]) if ring_turns else (0.0, 0.0)
            phi = zr * (thc - thr + (ref_c - ref_r) * t)
            d_sp, f_sp, _, _ = state(i, ths, thc, thp, thr, q_t[0], q_t[1], q_t[2], wr, k_sp(phi - g_sp), 0.0,
                                     ref_s * t, ref_c * t, ref_p * t, ref_r * t)
            out = [f_sp * rbs, -f_sp * (rbs + rbp), f_sp * rbp]
            if ring_turns:
                out.append(0.0)
            return out
        return force_sp

    def force_rp(mbs, t, item, q, q_t):
        thc, thp = q[0], q[1]
        thr, wr = (q[2], q_t[2]) if ring_turns else (0.0, 0.0)
        phi = zr * (thc - thr + (ref_c - ref_r) * t)
        # the sun angle does not enter the ring-planet mesh; pass the carrier's so the unused sp part is finite
        _, _, d_rp, f_rp = state(i, thc, thc, thp, thr, q_t[0], q_t[0], q_t[1], wr, 0.0, k_rp(phi - g_rp),
                                 ref_c * t, ref_c * t, ref_p * t, ref_r * t)
        out = [-f_rp * (rbr - rbp), -f_rp * rbp]
        if ring_turns:
            out.append(f_rp * rbr)
        return out
    return force_rp


def _mesh_sensor_functions(law: StageMeshLaw, ltg: Callable[[], list[int]], ring_turns: bool,
                           reference_speeds=(0.0,) * 4):
    """Sensor user functions: the mesh state recomputed from the converged coordinates (never from the
    solver's last residual call, which may be a perturbed Jacobian evaluation). Results are cached per
    time so that 2N per-mesh sensors cost one evaluation."""
    fns = planet_mesh_functions(law, reference_speeds)
    state = fns.state
    ref_s, ref_c, ref_p, ref_r = reference_speeds
    n = law.number_of_planets
    zr = law.teeth_ring / (2.0 * math.pi)
    cache: dict[str, Any] = {"t": None, "values": None}

    def evaluate(mbs, t):
        if cache["t"] == t:
            return cache["values"]
        index = ltg()
        q_all = mbs.systemData.GetODE2Coordinates()
        v_all = mbs.systemData.GetODE2Coordinates_t()
        q = [float(q_all[j]) for j in index]
        v = [float(v_all[j]) for j in index]
        thr, wr = (q[2 + n], v[2 + n]) if ring_turns else (0.0, 0.0)
        phi = zr * (q[1] - thr + (ref_c - ref_r) * t)
        values = []
        for i in range(n):
            values.append(state(i, q[0], q[1], q[2 + i], thr, v[0], v[1], v[2 + i], wr,
                                fns.k_sp[i](phi - law.gamma_sp[i]), fns.k_rp[i](phi - law.gamma_rp[i]),
                                ref_s * t, ref_c * t, ref_p * t, ref_r * t))
        cache["t"], cache["values"] = t, values
        return values

    def per_mesh(i: int, kind: str):
        offset = 0 if kind == "sp" else 2

        def sensor(mbs, t, sensorNumbers, factors, configuration):
            s = evaluate(mbs, t)[i]
            return [s[offset], s[offset + 1]]
        return sensor

    def grouped(mbs, t, sensorNumbers, factors, configuration):
        s = evaluate(mbs, t)
        return ([x[0] for x in s] + [x[2] for x in s] + [x[1] for x in s] + [x[3] for x in s])

    return per_mesh, grouped



def initial_state(gearbox: GearboxParameters, law: StageMeshLaw, carrier_speed: float, carrier_torque: float
                  ) -> tuple[list[float], list[float]]:
    """Initial angles and speeds [sun, carrier, planets] [rad, rad/s]: rigid motion at ``carrier_speed`` plus
    the static deflections of ``carrier_torque`` with the mean stiffness (docs/model.md section 3).

    Meshes with a constant transmission-error offset e0 (a planet position error, docs/model.md section 9)
    share the load unequally: with the carrier at 0, planet i's two meshes in series carry
    F_i = k_eq (u − e0_sp,i − e0_rp,i), k_eq = k̄_sp k̄_rp/(k̄_sp + k̄_rp), Σ F_i = T_c/(rb_s + rb_r), u = −rb_s θ_s;
    under 'contact_loss' a planet whose F_i would be negative carries nothing (solved again without it)."""
    n = law.number_of_planets
    k_sp, k_rp = law.mean_stiffness_sp, law.mean_stiffness_rp
    offsets = [m_sp.te_offset + m_rp.te_offset for m_sp, m_rp in zip(law.meshes_sp, law.meshes_rp)]
    speeds = [sun_speed_from_carrier(gearbox, carrier_speed), carrier_speed] + \
        [planet_speed_absolute(gearbox, carrier_speed)] * n
    if not any(offsets):
        force = static_mesh_force(gearbox, carrier_torque)
        d_sp, d_rp = force / k_sp, force / k_rp
        th_p = d_rp / law.rb_planet  # carrier at 0
        th_s = -(d_sp + law.rb_planet * th_p) / law.rb_sun
        return [th_s, 0.0] + [th_p] * n, speeds
    k_eq = k_sp * k_rp / (k_sp + k_rp)
    total = carrier_torque / (law.rb_sun + law.rb_ring)
    active = list(range(n))
    while True:
        u = (total / k_eq + sum(offsets[i] for i in active)) / len(active)
        forces = [k_eq * (u - offsets[i]) if i in active else 0.0 for i in range(n)]
        losing = [i for i in active if forces[i] < 0.0]
        if law.contact_law != "contact_loss" or not losing or len(losing) == len(active):
            break
        active = [i for i in active if i not in losing]
    th_s = -u / law.rb_sun
    # δ_rp,i = rb_p θ_i − e0_rp,i = F_i/k_rp (a planet without load: its ring mesh just touching)
    th_p = [(forces[i] / k_rp + law.meshes_rp[i].te_offset) / law.rb_planet for i in range(n)]
    return [th_s, 0.0] + th_p, speeds



# --- the kernel path (mbs_models.kernels): the same law as generated straight-line code ---------------------

def _stage_kernels(law: StageMeshLaw, ring_turns: bool, ref4, choice: str, sun_torque: dict | None = None):
    """(kernels, record) of the law's description with backend ``choice``, or None when the law has no
    description (a user's stiffness function) or ``choice`` resolves to the readable path."""
    from . import kernels as _kernels
    backend = _kernels.resolve_backend(choice)
    desc = law.description(ref4, ring_turns) if backend is not None else None
    if not _kernels.supports(desc):  # a user's law, or a modifier kind the generator does not know yet
        return None
    if sun_torque is not None:
        desc["sun_torque"] = sun_torque
    return _kernels.compile_kernels(desc, backend), [None, None, None]


def _kernel_functions(kern, analytic_jacobian: bool, record: list, fluxes=None):
    """(forceUserFunction, {'jacobianUserFunction': ...} or {}) of loaded kernels."""
    from . import kernels as _kernels
    # the record is read only where the generator's torque rides on the connector (the fused separate form)
    force = _kernels.exudyn_force_function(kern, fluxes, record if fluxes is not None else None)
    return force, ({"jacobianUserFunction": _kernels.exudyn_jacobian_function(kern)} if analytic_jacobian else {})


def _kernel_extra(compiled, analytic_jacobian: bool) -> dict:
    if compiled is None:
        return {"kernels": None}
    return {"kernels": compiled[0], "last_call": compiled[1], "analytic_jacobian": analytic_jacobian}


def planar_kernels_available(law: StageMeshLaw, choice: str | None) -> bool:
    """Whether a planar stage of ``law`` runs on generated kernels with backend ``choice`` (None, 'none' or
    a law without a description, e.g. a user's stiffness function: the readable functions)."""
    from . import kernels as _kernels
    if choice is None or _kernels.resolve_backend(choice) is None:
        return False
    return _kernels.supports(law.description(fidelity="planar"))


def planar_kernel_description(items: PlanetaryStageItems) -> dict:
    """The description a planar stage's kernels are generated from: its law's
    (``law.description(fidelity='planar')``), whether the ring is a body, and the elastic bearings the kernel
    carries (``items.extra['kernel_bearings']``, :func:`mbs_models.planar.add_planar_stage`)."""
    desc = items.law.description(fidelity="planar")
    desc["ring_body"] = items.node_ring is not None
    if items.extra.get("kernel_bearings"):
        desc["bearings"] = {member: [float(k), float(c)] for member, (k, c) in items.extra["kernel_bearings"].items()}
    if items.extra.get("layout"):  # minimal coordinates (mbs_models.planar_minimal)
        desc["layout"] = dict(items.extra["layout"])
    return desc


def _use_planar_kernels(mbs, items: PlanetaryStageItems, choice: str, analytic_jacobian: bool = True) -> None:
    """Replace the planar connector's force function by the generated planar kernel (the same law,
    mbs_models.kernels.planar_force_source) and, with ``analytic_jacobian``, give it the analytic Jacobian
    (planar_jacobian_source); keeps the readable function when the law has no kernel."""
    from . import kernels as _kernels
    backend = _kernels.resolve_backend(choice)
    items.extra["kernels"] = None
    desc = planar_kernel_description(items) if backend is not None else None
    if not _kernels.supports(desc):
        if items.extra.get("kernel_bearings"):  # the readable force function has no bearings of its own
            raise ParameterError("kernels", choice, "the stage's bearings were left to a kernel this law has not")
        return
    kern = _kernels.compile_kernels(desc, backend)
    mbs.SetObjectParameter(items.mesh_connectors[0], "forceUserFunction", _kernels.exudyn_force_function(kern))
    if analytic_jacobian:  # Σ (f_ode2 k + f_ode2_t d) g gᵀ at the current q (mbs_models.kernels.planar_jacobian_source)
        import exudyn as exu
        pair = _kernels.PairKernels(backend=kern.backend, source=kern.source, force=kern.force, jacobian=kern.jacobian,
                                    size=kern.size, arguments=kern.force_arguments)
        _, jacobian = _kernels.exudyn_pair_functions(pair, exu.MatrixContainer())
        mbs.SetObjectParameter(items.mesh_connectors[0], "jacobianUserFunction", jacobian)
    items.extra["kernels"] = kern
    items.extra["analytic_jacobian"] = analytic_jacobian
    # [t, q, q_t] of the connector's last call, written once T_em rides on it (_add_planar_kernel_sun_torque)
    items.extra["last_call"] = [None, None, None]


def _flux_reader(mbs, flux_node: int):
    """fluxes() → the six flux linkages [Wb] of the current iterate, as floats, from ``flux_node``'s ODE1
    coordinates (their indices are read at the first call: they exist after Assemble)."""
    ode1 = mbs.systemData.GetODE1Coordinates
    where: list = []

    def fluxes():
        # floats, not numpy scalars: tolist() and unpacking cost half of unpacking the array (measured)
        if not where:  # ODE1 indices exist after Assemble
            start = int(list(mbs.systemData.GetNodeLTGODE1(flux_node))[0])
            where.append(start)
            where.append(start == 0 and len(ode1()) == 6)
        if where[1]:
            return ode1().tolist()
        start = where[0]
        return ode1()[start:start + 6].tolist()
    return fluxes


def _add_kernel_sun_torque(mbs, items: PlanetaryStageItems, ring_turns: bool, ref4, description: dict,
                           flux_node: int) -> None:
    """Regenerate the connector's kernels with T_em (``description``, e.g. {"kind": "abc_machine", ...}) on the
    sun; the six fluxes are read from ``flux_node``'s ODE1 coordinates at each call."""
    if flux_node is None:
        raise ParameterError("flux_node", None, "a sun torque from a description needs the flux node")
    backend = items.extra["kernels"].backend
    kern, _ = _stage_kernels(items.law, ring_turns, ref4, backend, sun_torque=description)
    record = items.extra["last_call"]
    force, jacobian = _kernel_functions(kern, items.extra["analytic_jacobian"], record, _flux_reader(mbs, flux_node))
    mbs.SetObjectParameter(items.mesh_connectors[0], "forceUserFunction", force)
    items.extra["kernels"] = kern


def _add_planar_kernel_sun_torque(mbs, items: PlanetaryStageItems, description: dict, flux_node: int) -> None:
    """The planar connector's force kernel regenerated with T_em (``description``, the machine's) on the sun's
    rotation (its coordinate 2): the same Q = −Σ F ∂δ/∂q plus T_em(θ_sun, ψ), the six fluxes read from
    ``flux_node``'s ODE1 coordinates at each call, so the generator's torque needs no load user function of its
    own (three Python calls a step). The connector's analytic Jacobian stays the meshes' (T_em's ∂/∂θ_sun left
    out, as in the torsional fused form). Each call's [t, q, q_t] goes into ``items.extra['last_call']``, which
    the generator's 'matrix' pre-step reads instead of asking Exudyn for the rotor's state."""
    from . import kernels as _kernels
    if flux_node is None:
        raise ParameterError("flux_node", None, "a sun torque from a description needs the flux node")
    desc = planar_kernel_description(items)
    desc["sun_torque"] = description
    kern = _kernels.compile_kernels(desc, items.extra["kernels"].backend)
    mbs.SetObjectParameter(items.mesh_connectors[0], "forceUserFunction",
                           _kernels.exudyn_force_function(kern, _flux_reader(mbs, flux_node), items.extra["last_call"]))
    items.extra["kernels"] = kern


def use_pair_kernels(mbs, connector: int, law, fidelity: str, reference_speeds, choice: str):
    """Give a parallel pair's connector its generated force and analytic Jacobian (mbs_models.kernels.
    parallel_source, the same law as mbs_models.parallel's readable function); returns the loaded kernels, or
    None when ``choice`` resolves to the readable path or the law has no description (a user's stiffness)."""
    import exudyn as exu

    from . import kernels as _kernels
    backend = _kernels.resolve_backend(choice)
    desc = law.description() if backend is not None else None
    if desc is None or not _kernels.supports({"meshes": [desc["mesh"]]}):
        return None
    desc.update(fidelity=fidelity, reference_speeds=[float(x) for x in reference_speeds])
    kern = _kernels.compile_parallel(desc, backend)
    force, jacobian = _kernels.exudyn_pair_functions(kern, exu.MatrixContainer())
    mbs.SetObjectParameter(connector, "forceUserFunction", force)
    mbs.SetObjectParameter(connector, "jacobianUserFunction", jacobian)
    return kern
