"""Kinematics of a planetary stage with fixed ring (plain numpy, no Exudyn).

Angles and speeds are absolute and positive in the carrier's drive direction
(docs/model.md section 3). Zero mesh deflection gives the relations used here,
which follow the base radii (the tooth counts only count mesh cycles).
"""
from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass

import numpy as np

from . import mesh as _mesh
from .mesh import waveform_stiffness
from .mesh_law import MeshLaw, TableStiffness, as_stiffness, same_law
from .parameters import GearboxParameters, ToothProfileSettings, stage_geometry, stage_inertia
from .validation import ParameterError, require_choice, require_positive
from .waveforms import MESH as MESH_WAVEFORMS, SMOOTH_EDGED


def carrier_speed_from_sun(gearbox: GearboxParameters, sun_speed: float) -> float:
    """ω_c = ω_s / (1 + rb_r/rb_s) [rad/s] at zero deflection."""
    return sun_speed * gearbox.sun.base_radius / (gearbox.sun.base_radius + gearbox.ring.base_radius)


def planet_speed_absolute(gearbox: GearboxParameters, carrier_speed: float) -> float:
    """Absolute planet speed ω_p = ω_c (1 − rb_r/rb_p) [rad/s]: negative, opposite to the carrier."""
    return carrier_speed * (1.0 - gearbox.ring.base_radius / gearbox.planet.base_radius)


# the spacing of doubles relative to their size (2^-52): an angle Θ [rad] is held to about Θ·2^-52
DOUBLE_SPACING = 2.0 ** -52
# Newton's absolute tolerance over the estimated rounding floor of absolute angles
# (absolute_angle_newton_tolerance: 4 x the estimate is 6 x the largest stalled residual measured)
ROUNDING_FLOOR_MARGIN = 4.0


def absolute_angle_newton_tolerance(law, largest_angle: float, floor_tolerance: float = 1e-4) -> float:
    """Newton's absolute tolerance [N] for a stage held in absolute angles that reach ``largest_angle`` [rad]
    (``law``: a planetary stage's :class:`StageMeshLaw`, or a parallel stage's law: one mesh, rb_1 + rb_2).

    An angle Θ is stored to Θ·2^-52, so every mesh deflection δ = rb_s θ_s + rb_p θ_p − ... carries a
    rounding of about (rb_s + rb_p) Θ 2^-52 and its force k̄ times that, whatever Newton does: the residual
    cannot fall much below

        r_floor = sqrt(2N) · max(k̄_sp, k̄_rp) · (rb_s + rb_p) · Θ · 2^-52    (2N meshes)

    A fixed tolerance is therefore met at the start and missed once the angles have grown. The planar
    example (examples/planar_bearings.toml, 4 planets; r_floor = 1.37e-7 N per rad) stopped at t = 7.38 s
    of 11 s (the sun at 1210 rad) with "Newton did not converge (residual 1.06e-4, contractivity 0.97)"
    against 1e-4, with every member's speed within 0.24 % of its start; the same steady state started 170
    and 340 carrier turns on (the sun at 3267 and 6535 rad) failed at its 6th and 1st step with residuals
    1.8e-4 and 3.3e-4: 5e-8 to 9e-8 N per rad, proportional to the angle. Returns
    max(``floor_tolerance``, :data:`ROUNDING_FLOOR_MARGIN` · r_floor): 1e-4 for runs of about a second,
    1e-3 for 11 s of that example, where 1e-3 and 1e-4 gave the same line table within 3e-5 dB (0.2 s +
    1 s; two Newton iterations per step either way: the second lands on the floor).
    """
    floor = law.rounding_floor_per_rad() * abs(largest_angle)  # the stage's law knows its meshes
    return max(floor_tolerance, ROUNDING_FLOOR_MARGIN * floor)


def mesh_frequency(gearbox: GearboxParameters, carrier_speed: float) -> float:
    """Mesh frequency f_m = Z_r f_c [Hz] (eq. (25): Z_s Z_r/(Z_s + Z_r) f_sg at zero deflection)."""
    return gearbox.ring.teeth * carrier_speed / (2.0 * math.pi)


@dataclass(frozen=True)
class CharacteristicFrequencies:
    """Gearbox frequencies of eq. (25) [Hz] at one operating point."""

    f_sg: float  # sun (output shaft) rotation
    f_p: float  # planet rotation, absolute, as a positive frequency
    f_c: float  # carrier rotation
    f_m: float  # mesh


def characteristic_frequencies(gearbox: GearboxParameters, sun_speed: float,
                               carrier_speed: float | None = None,
                               planet_speed: float | None = None) -> CharacteristicFrequencies:
    """Eq. (25) from measured mean speeds [rad/s]; speeds not given follow from the sun's by kinematics.

    f_sg = ω_s/2π, f_p = |ω_p|/2π, f_m = Z_r ω_c / 2π.
    """
    if carrier_speed is None:
        carrier_speed = carrier_speed_from_sun(gearbox, sun_speed)
    if planet_speed is None:
        planet_speed = planet_speed_absolute(gearbox, carrier_speed)
    two_pi = 2.0 * math.pi
    return CharacteristicFrequencies(
        f_sg=abs(sun_speed) / two_pi,
        f_p=abs(planet_speed) / two_pi,
        f_c=abs(carrier_speed) / two_pi,
        f_m=mesh_frequency(gearbox, abs(carrier_speed)),
    )


# ---------------------------------------------------------------------------
# Mesh deflections, mesh law constants, post-processing, time-step limit
# ---------------------------------------------------------------------------

FIDELITIES = ("torsional", "planar")


def sun_speed_from_carrier(gearbox: GearboxParameters, carrier_speed: float) -> float:
    """ω_s = (1 + rb_r/rb_s) ω_c [rad/s] at zero deflection (docs/model.md section 3)."""
    return carrier_speed * (1.0 + gearbox.ring.base_radius / gearbox.sun.base_radius)


def planet_speed_relative(gearbox: GearboxParameters, carrier_speed: float) -> float:
    """Planet speed on its pin, relative to the carrier: ω_p − ω_c = −(rb_r/rb_p) ω_c [rad/s]."""
    return -carrier_speed * gearbox.ring.base_radius / gearbox.planet.base_radius


def mesh_deflections(rb_sun: float, rb_planet: float, rb_ring: float, theta_sun, theta_carrier, theta_planet,
                     theta_ring=0.0):
    """Line-of-action deflections of the sun–planet and ring–planet meshes [m], torsional form, docs/model.md section 3:

        δ_sp,i = rb_s (θ_c − θ_s) + rb_p (θ_c − θ_i)
        δ_rp,i = rb_r (θ_c − θ_r) + rb_p (θ_i − θ_c)

    without the transmission error (which the caller subtracts: δ − e). δ > 0 means teeth pressed under the
    nominal drive. Angles [rad] may be floats or arrays (broadcast); applied to speeds it gives δ̇. This is the
    one deflection function of the package: the solver's user functions, the sensors, the post-processing and
    the planar model's rotational part all call it.
    """
    relative_planet = theta_planet - theta_carrier
    return (rb_sun * (theta_carrier - theta_sun) - rb_planet * relative_planet,
            rb_ring * (theta_carrier - theta_ring) + rb_planet * relative_planet)


def mesh_phase(teeth_ring: int, theta_carrier, theta_ring=0.0):
    """The stage's mesh phase [cycles], φ = Z_r (θ_c − θ_r)/2π (docs/model.md section 3), angles [rad].

    Both meshes of every planet advance at this one rate, set by the tooth counts (teeth are counted, not
    measured): planet i's sun mesh is at x = φ − γ_sp,i, its ring mesh at x = φ − γ_rp,i. With Table II's radii,
    Z_s (θ_s − θ_c)/2π would drift from it by 6e-5 of the rate (0.36 cycles over a 10 s record)."""
    return teeth_ring * (np.asarray(theta_carrier, dtype=float) - theta_ring) / (2.0 * math.pi)


@dataclass(frozen=True)
class StageMeshLaw:
    """Every mesh law of a planetary stage, resolved once from the parameters (SI units): the geometry the
    deflections need, one :class:`~mbs_models.mesh_law.MeshLaw` per mesh (stiffness by mesh phase, its
    phase offset γ, damping, contact law, fault modifiers) and the transmission error (17).

    The Exudyn connectors (both fidelities and profiles), the sensors, the linearisation and
    :func:`mesh_deflections_and_forces` all use this object, so the law that ran is the law reported.
    """

    rb_sun: float
    rb_planet: float
    rb_ring: float
    teeth_sun: int
    teeth_planet: int
    teeth_ring: int
    planet_angles: tuple[float, ...]  # ψ_n [rad]
    meshes_sp: tuple[MeshLaw, ...]  # one per planet
    meshes_rp: tuple[MeshLaw, ...]
    te_form: str
    te_amplitudes: tuple[float, float, float]  # (sun, planet, ring) [m]
    te_phases: tuple[float, float, float]  # [rad]
    centre_distance: float = 0.0  # a [m] (planar deflections)
    pressure_angle_sp: float = 0.0  # α_s [rad]
    pressure_angle_rp: float = 0.0  # α_r [rad]
    waveform: str = "fourier"  # the named waveform the meshes were built from ('user' for a user's law)
    contact_ratio_sp: float = 1.0
    contact_ratio_rp: float = 1.0
    k_min_sp: float = 0.0  # single-pair stiffness [N/m] the named waveform used
    k_min_rp: float = 0.0

    @property
    def number_of_planets(self) -> int:
        return len(self.planet_angles)

    @property
    def gamma_sp(self) -> tuple[float, ...]:
        return tuple(m.gamma for m in self.meshes_sp)

    @property
    def gamma_rp(self) -> tuple[float, ...]:
        return tuple(m.gamma for m in self.meshes_rp)

    @property
    def mean_stiffness_sp(self) -> float:
        return self.meshes_sp[0].mean_stiffness

    def rounding_floor_per_rad(self) -> float:
        """How the rounding of absolute angles shows in the mesh forces [N per rad of angle]:
        √(2N) k̄ (rb_s + rb_p) 2⁻⁵² (2N meshes; :func:`absolute_angle_newton_tolerance`)."""
        return (math.sqrt(2 * self.number_of_planets) * max(self.mean_stiffness_sp, self.mean_stiffness_rp)
                * (self.rb_sun + self.rb_planet) * DOUBLE_SPACING)

    @property
    def mean_stiffness_rp(self) -> float:
        return self.meshes_rp[0].mean_stiffness

    @property
    def damping_sp(self) -> float:
        return self.meshes_sp[0].damping

    @property
    def damping_rp(self) -> float:
        return self.meshes_rp[0].damping

    @property
    def contact_law(self) -> str:
        return self.meshes_sp[0].contact_law

    @property
    def in_phase(self) -> bool:
        """All sun–planet meshes share one healthy law and phase, and all ring–planet meshes another: one
        stiffness evaluation per kind serves every planet."""
        return same_law(self.meshes_sp) and same_law(self.meshes_rp)

    @property
    def healthy(self) -> bool:
        return all(m.healthy for m in self.meshes_sp + self.meshes_rp)

    def mesh_phase(self, theta_carrier, theta_ring=0.0):
        """φ [cycles] of :func:`mesh_phase` for this stage."""
        return mesh_phase(self.teeth_ring, theta_carrier, theta_ring)

    def with_modifiers(self, modifiers: dict) -> "StageMeshLaw":
        """The law with fault modifiers added: ``modifiers[(i, 'sp'|'rp')]`` = list of modifiers (objects or
        description dicts) for planet i's sun or ring mesh."""
        sp, rp = list(self.meshes_sp), list(self.meshes_rp)
        n = self.number_of_planets
        for (i, kind), mods in modifiers.items():
            if kind not in ("sp", "rp") or not (isinstance(i, int) and 0 <= i < n):
                raise ParameterError("modifiers", (i, kind), f"must be keyed (planet 0..{n - 1}, 'sp' or 'rp')")
            target = sp if kind == "sp" else rp
            target[i] = target[i].with_modifiers(*mods)
        return dataclasses.replace(self, meshes_sp=tuple(sp), meshes_rp=tuple(rp))

    def description(self, reference_speeds=(0.0, 0.0, 0.0, 0.0), ring_turns: bool = False,
                    fidelity: str = "torsional") -> dict | None:
        """The whole stage law as data for :mod:`mbs_models.kernels` (None when a mesh has a user's callable)."""
        meshes = []
        for kind, laws in (("sp", self.meshes_sp), ("rp", self.meshes_rp)):
            for i, law in enumerate(laws):
                d = law.description()
                if d is None:
                    return None
                meshes.append({"planet": i, "kind": kind, **d})
        return {"fidelity": fidelity, "planets": self.number_of_planets, "ring_turns": bool(ring_turns),
                "rb": [self.rb_sun, self.rb_planet, self.rb_ring],
                "teeth": [self.teeth_sun, self.teeth_planet, self.teeth_ring], "psi": list(self.planet_angles),
                "centre_distance": self.centre_distance, "alpha": [self.pressure_angle_sp, self.pressure_angle_rp],
                "reference_speeds": [float(x) for x in reference_speeds], "phase": {"teeth_ring": self.teeth_ring},
                "meshes": meshes,
                "te": {"form": self.te_form, "amplitudes": list(self.te_amplitudes), "phases": list(self.te_phases)}}


def resolve_mesh_law(gearbox: GearboxParameters, sun_extra_inertia: float = 0.0, waveform: str | None = None,
                     phasing: str | None = None, contact_law: str | None = None, te_form: str | None = None,
                     transmission_error: bool = True, damping: bool = True, stiffness=None,
                     modifiers: dict | None = None) -> StageMeshLaw:
    """The stage's mesh laws: stiffness (20)-(23), phasing, TE (17), damping (18)-(19), faults.

    The keyword overrides replace the corresponding ``gearbox.mesh`` / ``gearbox.transmission_error`` setting
    (names are checked: a wrong one raises ParameterError listing the valid ones). ``sun_extra_inertia``
    [kg·m²] is what is lumped into the sun (generator rotor), which enters eq. (18).
    ``transmission_error=False`` zeroes the TE amplitudes, ``damping=False`` the mesh damping.
    stiffness : a user's law instead of the named waveform: one stiffness (a callable k(x) [N/m] of the mesh
        phase x [cycles], or a stiffness object of :mod:`mbs_models.mesh_law`) for every mesh, or a dict
        ``{"sp": ..., "rp": ...}``; the damping (18)-(19) then uses its mean
    modifiers : fault modifiers per mesh, ``{(planet, 'sp'|'rp'): [...]}`` (:meth:`StageMeshLaw.with_modifiers`)
    """
    mesh = gearbox.mesh
    waveform = require_choice("waveform", waveform if waveform is not None else mesh.waveform,
                              MESH_WAVEFORMS)
    phasing = require_choice("phasing", phasing if phasing is not None else mesh.phasing, _mesh.PHASINGS)
    contact_law = require_choice("contact_law", contact_law if contact_law is not None else mesh.contact_law,
                                 _mesh.CONTACT_LAWS)
    te = gearbox.transmission_error
    te_form = require_choice("te_form", te_form if te_form is not None else te.form, _mesh.TE_FORMS)
    geo = stage_geometry(gearbox)
    if stiffness is None and waveform == "energy":
        k_sp, k_rp = energy_stiffness(gearbox)
    elif stiffness is None:
        k_sp = waveform_stiffness(waveform, geo.k_min_sp, geo.contact_ratio_sp, mesh.harmonics, mesh.smoothing)
        k_rp = waveform_stiffness(waveform, geo.k_min_rp, geo.contact_ratio_rp, mesh.harmonics, mesh.smoothing)
    else:
        pair = stiffness if isinstance(stiffness, dict) and set(stiffness) == {"sp", "rp"} else \
            {"sp": stiffness, "rp": stiffness}
        k_sp, k_rp = as_stiffness(pair["sp"]), as_stiffness(pair["rp"])
        waveform = "user"
    inertia = stage_inertia(gearbox, sun_extra_inertia)
    zeta = mesh.damping_ratio if damping else 0.0
    d_sp = _mesh.mesh_damping_sun_planet(zeta, k_sp.mean, inertia.inertia_sun, inertia.inertia_planet,
                                         gearbox.sun.base_radius, gearbox.planet.base_radius)
    d_rp = _mesh.mesh_damping_ring_planet(zeta, k_rp.mean, inertia.inertia_planet, gearbox.planet.base_radius)
    gamma_sp, gamma_rp = _mesh.mesh_phases(phasing, gearbox.sun.teeth, gearbox.ring.teeth, gearbox.planet_angles,
                                           mesh.sun_ring_phase)
    amplitudes = (te.amplitude_sun, te.amplitude_planet, te.amplitude_ring) if transmission_error else (0.0,) * 3
    law = StageMeshLaw(
        rb_sun=gearbox.sun.base_radius, rb_planet=gearbox.planet.base_radius, rb_ring=gearbox.ring.base_radius,
        teeth_sun=gearbox.sun.teeth, teeth_planet=gearbox.planet.teeth, teeth_ring=gearbox.ring.teeth,
        planet_angles=tuple(gearbox.planet_angles),
        meshes_sp=tuple(MeshLaw(k_sp, float(g), d_sp, contact_law) for g in gamma_sp),
        meshes_rp=tuple(MeshLaw(k_rp, float(g), d_rp, contact_law) for g in gamma_rp),
        te_form=te_form, te_amplitudes=amplitudes, te_phases=(te.phase_sun, te.phase_planet, te.phase_ring),
        centre_distance=gearbox.centre_distance, pressure_angle_sp=geo.pressure_angle_sp,
        pressure_angle_rp=geo.pressure_angle_rp, waveform=waveform, contact_ratio_sp=geo.contact_ratio_sp,
        contact_ratio_rp=geo.contact_ratio_rp, k_min_sp=geo.k_min_sp, k_min_rp=geo.k_min_rp)
    return law.with_modifiers(modifiers) if modifiers else law


ENERGY_SAMPLES = 256  # points per mesh cycle of the potential-energy table


def energy_stiffness(gearbox: GearboxParameters):
    """The potential-energy mesh stiffness of the sun–planet and ring–planet meshes (docs/model.md section 9;
    :mod:`mbs_models.tooth_stiffness`), as :class:`~mbs_models.mesh_law.TableStiffness` of one cycle with the
    pair-entry jumps smoothed over ``gearbox.mesh.smoothing`` cycles (a time integration cannot follow a jump;
    docs/model.md section 6). The profiles follow from the gears' base and tip radii and
    ``gearbox.tooth_profile``. The planet drives the sun; the carrier's pin drives the planet against the ring."""
    from . import tooth_stiffness as ts
    settings = gearbox.tooth_profile or ToothProfileSettings()
    sun, planet, ring = ts.profiles_from_stage(gearbox, settings.pressure_angle, settings.dedendum_clearance,
                                               settings.fillet_radius, settings.addendum)
    a = gearbox.centre_distance
    tables = (ts.mesh_stiffness_cycle(sun, planet, a, ENERGY_SAMPLES, driver="gear"),
              ts.mesh_stiffness_cycle(planet, ring, a, ENERGY_SAMPLES, driver="pinion"))
    return tuple(TableStiffness(tuple(float(v) for v in t)).smoothed(gearbox.mesh.smoothing) for t in tables)


@dataclass(frozen=True)
class MeshHistory:
    """Every mesh's state over a record, arrays of shape (samples, N planets), SI units."""

    time: np.ndarray
    deflection_sp: np.ndarray  # m, δ − e
    deflection_rp: np.ndarray
    deflection_rate_sp: np.ndarray  # m/s
    deflection_rate_rp: np.ndarray
    stiffness_sp: np.ndarray  # N/m
    stiffness_rp: np.ndarray
    force_sp: np.ndarray  # N
    force_rp: np.ndarray

    @property
    def min_force(self) -> float:
        """The smallest mesh force of the record [N] (< 0: the linear law lets the teeth pull)."""
        return float(min(self.force_sp.min(), self.force_rp.min()))


def _finish_meshes(law: StageMeshLaw, phi, phi_rate, geometric, te_values) -> MeshHistory | dict:
    """Stiffness, transmission error of the modifiers, and force of every mesh from the geometric deflections
    (numpy; shared by the torsional and the planar post-processing). geometric = (δ_sp, δ_rp, δ̇_sp, δ̇_rp)
    without any TE, shape (samples, N); te_values = eq. (17)'s (e_sp, e_rp, ė_sp, ė_rp)."""
    d_sp, d_rp, v_sp, v_rp = geometric
    e_sp, e_rp, ed_sp, ed_rp = te_values
    n = law.number_of_planets
    shape = (np.shape(phi)[0], n)
    # written column by column into arrays made once (a column_stack of lists copied every series again)
    cols = {name: np.empty(shape) for name in ("d_sp", "d_rp", "v_sp", "v_rp", "k_sp", "k_rp", "f_sp", "f_rp")}
    healthy_k: dict = {}  # in-phase healthy meshes share one stiffness object and γ: evaluate it once
    for i in range(n):
        for kind, laws, d, v, e, ed in (("sp", law.meshes_sp, d_sp, v_sp, e_sp, ed_sp),
                                        ("rp", law.meshes_rp, d_rp, v_rp, e_rp, ed_rp)):
            mesh = laws[i]
            x = phi - mesh.gamma
            delta, rate = cols[f"d_{kind}"][:, i], cols[f"v_{kind}"][:, i]
            np.subtract(d[:, i], _column(e, i), out=delta)
            np.subtract(v[:, i], _column(ed, i), out=rate)
            if mesh.te_pulses:  # a fault's TE (the law's constant offset alone has no slope)
                extra, slope = mesh.te(x)
                delta -= extra
                rate -= slope * phi_rate
            elif mesh.te_offset:
                delta -= mesh.te_offset
            if mesh.stiffness_pulses:
                k = mesh.stiffness_at(x)
            else:
                key = (id(mesh.stiffness), mesh.gamma)
                if key not in healthy_k:
                    healthy_k[key] = mesh.stiffness_at(x)
                k = healthy_k[key]
            cols[f"k_{kind}"][:, i] = k
            cols[f"f_{kind}"][:, i] = mesh.force(k, delta, rate)
    return cols


def _column(values, i):
    values = np.asarray(values, dtype=float)
    return values[:, i] if values.ndim == 2 else values


def mesh_deflections_and_forces(law: StageMeshLaw, angles, speeds, time=None) -> MeshHistory:
    """Deflections, stiffnesses and forces of every mesh from recorded coordinates (torsional form).

    law : from :func:`resolve_mesh_law` (or ``PlanetaryStageItems.law``: the law that ran, faults included)
    angles, speeds : arrays (samples, 2 + N [+ 1]) in the stage's coordinate order
        [θ_sun, θ_carrier, θ_planet_0 .. θ_planet_N−1, (θ_ring if the ring turns)] [rad], [rad/s]
    time : sample times [s] (only stored)
    The same law as the solver's connectors (docs/model.md section 3; eqs. (17)-(20)), vectorised.
    """
    q = np.atleast_2d(np.asarray(angles, dtype=float))
    w = np.atleast_2d(np.asarray(speeds, dtype=float))
    n = law.number_of_planets
    if q.shape[1] not in (2 + n, 3 + n) or w.shape != q.shape:
        raise ParameterError("angles", q.shape, f"must have 2 + N = {2 + n} (or {3 + n} with a turning ring) "
                             f"columns, and speeds the same shape {w.shape}")
    ths, thc, thp = q[:, :1], q[:, 1:2], q[:, 2:2 + n]
    ws, wc, wp = w[:, :1], w[:, 1:2], w[:, 2:2 + n]
    thr = q[:, 2 + n] if q.shape[1] == 3 + n else 0.0
    wr = w[:, 2 + n] if q.shape[1] == 3 + n else 0.0
    psi = np.asarray(law.planet_angles)[None, :]
    d_sp, d_rp = mesh_deflections(law.rb_sun, law.rb_planet, law.rb_ring, ths, thc, thp, np.reshape(thr, (-1, 1)))
    v_sp, v_rp = mesh_deflections(law.rb_sun, law.rb_planet, law.rb_ring, ws, wc, wp, np.reshape(wr, (-1, 1)))
    te = _mesh.transmission_errors(law.te_form, law.te_amplitudes, law.te_phases, ths, thc, thp, psi,
                                   np.reshape(thr, (-1, 1)), ws, wc, wp, np.reshape(wr, (-1, 1)))
    phi = law.mesh_phase(q[:, 1], thr)
    phi_rate = law.mesh_phase(w[:, 1], wr)
    arr = _finish_meshes(law, phi, phi_rate, (d_sp, d_rp, v_sp, v_rp), te)
    t = np.arange(q.shape[0], dtype=float) if time is None else np.asarray(time, dtype=float)
    return MeshHistory(t, arr["d_sp"], arr["d_rp"], arr["v_sp"], arr["v_rp"], arr["k_sp"], arr["k_rp"], arr["f_sp"],
                       arr["f_rp"])


def static_mesh_force(gearbox: GearboxParameters, carrier_torque: float) -> float:
    """Static force of every mesh [N] with equal load sharing: F = T_c / (N (rb_s + rb_r)) (docs/model.md section 3)."""
    return carrier_torque / (gearbox.number_of_planets * (gearbox.sun.base_radius + gearbox.ring.base_radius))


def highest_excitation_frequency(gearbox: GearboxParameters, carrier_speed: float, waveform: str | None = None,
                                 harmonics: int | None = None) -> float:
    """Highest mesh-stiffness harmonic the run must resolve [Hz]: H·f_m.

    'fourier': H = its number of harmonics; 'smoothed': H = ceil(1/smoothing) (the kernel cuts above that);
    'rectangular' (infinitely many): H = ``harmonics`` (default the mesh setting's), the band the user
    wants resolved; 'constant': the transmission error's and rotations' frequencies only (H = 1).
    """
    waveform = require_choice("waveform", waveform or gearbox.mesh.waveform, MESH_WAVEFORMS)
    h = gearbox.mesh.harmonics if harmonics is None else harmonics
    if waveform in SMOOTH_EDGED:
        h = math.ceil(1.0 / gearbox.mesh.smoothing)
    elif waveform == "constant":
        h = 1
    return h * mesh_frequency(gearbox, abs(carrier_speed))


# Steps per period of the highest mesh-stiffness harmonic that check_time_step demands: the one rule
# for the package (the drive-train run uses this default too). Measured on the paper's full-load case
# (reference-motion formulation, converged Newton; README "Step and sampling rate"): at 4e-5 s (4.2 steps
# per period of 10 f_m) every line of the table stayed within 0.14 dB of a 1e-5 s run (3 f_m; the others
# within 0.04 dB), and an earlier study found the same at 5e-5 s (3.4 steps); the lines lie at or below
# 3 f_m, where even 5e-5 s leaves 11 steps per period. 4 keeps a margin and admits 4e-5 s, the largest
# step whose rate (25 kHz) is the output rate itself.
STEPS_PER_HARMONIC_PERIOD = 4.0


def check_time_step(gearbox: GearboxParameters, step: float, carrier_speed: float, waveform: str | None = None,
                    harmonics: int | None = None, steps_per_period: float = STEPS_PER_HARMONIC_PERIOD) -> float:
    """Refuse a time step [s] too coarse for the mesh frequency and the harmonics asked for.

    The limit is h_max = 1 / (steps_per_period · H · f_m), f_m = Z_r ω_c/2π (eq. (25)), H from
    :func:`highest_excitation_frequency`. With the default :data:`STEPS_PER_HARMONIC_PERIOD` = 4 steps per
    period of the highest harmonic the paper's case (10 harmonics of 597 Hz) allows 4.19e-5 s, so the
    run protocol's default 4e-5 s passes. Returns h_max.
    """
    step = require_positive("time_step", step)
    f_top = highest_excitation_frequency(gearbox, carrier_speed, waveform, harmonics)
    if f_top <= 0.0:
        return math.inf
    limit = 1.0 / (steps_per_period * f_top)
    if step > limit:
        raise ParameterError(
            "time_step", step,
            f"too coarse: the mesh stiffness reaches {f_top:.1f} Hz (harmonic {f_top / mesh_frequency(gearbox, abs(carrier_speed)):.0f} "
            f"of f_m = {mesh_frequency(gearbox, abs(carrier_speed)):.1f} Hz at carrier speed {carrier_speed:g} rad/s); "
            f"{steps_per_period:g} steps per period need a step <= {limit:.3e} s")
    return limit


def planar_mesh_deflections(rb_sun: float, rb_planet: float, rb_ring: float, centre_distance: float,
                            psi: float, alpha_sp: float, alpha_rp: float,
                            sun: tuple, theta_carrier, planet: tuple, ring: tuple = (0.0, 0.0, 0.0),
                            cos=math.cos, sin=math.sin):
    """Mesh deflections of planet n in the planar model [m] and their gradients (docs/model.md section 3).

    Lin and Parker (J. Vib. Acoust. 1999), written with inertial coordinates and the frame that turns with
    the carrier's actual angle θ_c, and with the sign of the torsional form (δ > 0 pressed):

        δ_sp = δ_sp,tors + x_s sin ψ_sn − y_s cos ψ_sn + ζ_n sin α_s + η_n cos α_s
        δ_rp = δ_rp,tors + x_r sin ψ_rn − y_r cos ψ_rn − ζ_n sin α_r + η_n cos α_r

    (the translation terms projected in the inertial frame at ψ_n + θ_c), δ_*,tors from
    :func:`mesh_deflections`. sun = (X_s, Y_s, θ_s), planet = (X_n, Y_n, θ_n), ring = (X_r, Y_r, θ_r): centre
    displacements [m] from the reference positions (0 for central members, a(cos ψ_n, sin ψ_n) for planets)
    and absolute angles [rad]. ζ_n, η_n are the planet's radial/tangential displacements from its nominal
    position a e_r(θ_c + ψ_n). The rigid-pin motion (ζ = η = 0, central members centred) gives the torsional
    deflections exactly, and the rotation of the frame enters only at second order.

    Returns (δ_sp, g_sp, δ_rp, g_rp): g_sp = ∂δ_sp/∂(X_s, Y_s, θ_s, θ_c, X_n, Y_n, θ_n),
    g_rp = ∂δ_rp/∂(θ_c, X_n, Y_n, θ_n, X_r, Y_r, θ_r); the generalized mesh forces are −F g.
    """
    xs, ys, ths = sun
    xp, yp, thp = planet
    xr, yr, thr = ring
    a = centre_distance
    big_psi = theta_carrier + psi
    cp, sp = cos(big_psi), sin(big_psi)
    px = a * cos(psi) + xp
    py = a * sin(psi) + yp
    zeta = cp * px + sp * py - a
    eta = -sp * px + cp * py
    ca_s, sa_s, ca_r, sa_r = math.cos(alpha_sp), math.sin(alpha_sp), math.cos(alpha_rp), math.sin(alpha_rp)
    cs, ss = cp * ca_s + sp * sa_s, sp * ca_s - cp * sa_s  # angle ψ_n + θ_c − α_s
    cr, sr = cp * ca_r - sp * sa_r, sp * ca_r + cp * sa_r  # angle ψ_n + θ_c + α_r
    d_sp_t, d_rp_t = mesh_deflections(rb_sun, rb_planet, rb_ring, ths, theta_carrier, thp, thr)
    d_sp = d_sp_t + xs * ss - ys * cs + zeta * sa_s + eta * ca_s
    d_rp = d_rp_t + xr * sr - yr * cr - zeta * sa_r + eta * ca_r
    g_sp = (ss, -cs, -rb_sun,
            rb_sun + rb_planet + xs * cs + ys * ss + eta * sa_s - (zeta + a) * ca_s,
            sa_s * cp - ca_s * sp, sa_s * sp + ca_s * cp, -rb_planet)
    g_rp = (rb_ring - rb_planet + xr * cr + yr * sr - eta * sa_r - (zeta + a) * ca_r,
            -sa_r * cp - ca_r * sp, -sa_r * sp + ca_r * cp, rb_planet,
            sr, -cr, -rb_ring)
    return d_sp, g_sp, d_rp, g_rp


def planar_mesh_deflections_and_forces(law: StageMeshLaw, coordinates, velocities, time=None) -> MeshHistory:
    """Every mesh's deflection and force from recorded planar coordinates (the planar model's law, vectorised).

    coordinates, velocities : arrays (samples, 3 (2 + N [+ 1])): (x, y, θ) of [sun, carrier, planets, (ring)]
        in the stage's node order, displacements [m] from the reference positions and absolute angles [rad]
    Uses :func:`planar_mesh_deflections` (Lin and Parker 1999, torsional sign) with numpy's cos/sin; δ̇ = g·q̇.
    """
    q = np.atleast_2d(np.asarray(coordinates, dtype=float))
    v = np.atleast_2d(np.asarray(velocities, dtype=float))
    n = law.number_of_planets
    if q.shape[1] not in (3 * (2 + n), 3 * (3 + n)) or v.shape != q.shape:
        raise ParameterError("coordinates", q.shape, f"must have 3 (2 + N) = {3 * (2 + n)} (or {3 * (3 + n)} with a "
                             f"ring body) columns, and velocities the same shape")
    ring_body = q.shape[1] == 3 * (3 + n)
    zero = np.zeros(q.shape[0])
    sun, sun_t = (q[:, 0], q[:, 1], q[:, 2]), (v[:, 0], v[:, 1], v[:, 2])
    thc, wc = q[:, 5], v[:, 5]
    j = 3 * (2 + n)
    ring = (q[:, j], q[:, j + 1], q[:, j + 2]) if ring_body else (zero, zero, zero)
    ring_t = (v[:, j], v[:, j + 1], v[:, j + 2]) if ring_body else (zero, zero, zero)
    geometric = {name: [] for name in ("d_sp", "d_rp", "v_sp", "v_rp")}
    te = {name: [] for name in ("e_sp", "e_rp", "ed_sp", "ed_rp")}
    for i, psi in enumerate(law.planet_angles):
        k = 6 + 3 * i
        planet, planet_t = (q[:, k], q[:, k + 1], q[:, k + 2]), (v[:, k], v[:, k + 1], v[:, k + 2])
        d_sp, g_sp, d_rp, g_rp = planar_mesh_deflections(law.rb_sun, law.rb_planet, law.rb_ring, law.centre_distance,
                                                         psi, law.pressure_angle_sp, law.pressure_angle_rp, sun, thc,
                                                         planet, ring, cos=np.cos, sin=np.sin)
        geometric["d_sp"].append(d_sp)
        geometric["d_rp"].append(d_rp)
        geometric["v_sp"].append(sum(g * r for g, r in zip(g_sp, (*sun_t, wc, *planet_t))))
        geometric["v_rp"].append(sum(g * r for g, r in zip(g_rp, (wc, *planet_t, *ring_t))))
        for name, value in zip(("e_sp", "e_rp", "ed_sp", "ed_rp"), _mesh.transmission_errors(
                law.te_form, law.te_amplitudes, law.te_phases, sun[2], thc, planet[2], psi, ring[2], sun_t[2], wc,
                planet_t[2], ring_t[2])):
            te[name].append(np.broadcast_to(value, thc.shape))
    stack = {name: np.column_stack(values) for name, values in {**geometric, **te}.items()}
    arr = _finish_meshes(law, law.mesh_phase(thc, ring[2]), law.mesh_phase(wc, ring_t[2]),
                         (stack["d_sp"], stack["d_rp"], stack["v_sp"], stack["v_rp"]),
                         (stack["e_sp"], stack["e_rp"], stack["ed_sp"], stack["ed_rp"]))
    t = np.arange(q.shape[0], dtype=float) if time is None else np.asarray(time, dtype=float)
    return MeshHistory(t, arr["d_sp"], arr["d_rp"], arr["v_sp"], arr["v_rp"], arr["k_sp"], arr["k_rp"], arr["f_sp"],
                       arr["f_rp"])
