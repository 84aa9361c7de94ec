"""A parallel-axis gear stage (pinion + wheel) added to a user's Exudyn ``mbs`` (docs/model.md section 10).

Physics (plain numpy / float functions, no Exudyn); the Exudyn builder is :mod:`mbs_models.parallel_builder`.

Conventions
-----------
* The stage's input gear drives its output gear: ``input = "wheel"`` (speed increasing, as in wind-turbine
  gearboxes) or ``input = "pinion"`` (reducing). Gear 1 denotes the input, gear 2 the output.
* Each gear's angle θ [rad] is counted positive in its own direction of rotation under the nominal drive
  (an external pair turns the two gears in opposite senses; counting each in its own sense keeps every
  speed of a chain positive). A planar body's inertia does not depend on the sense its rotation coordinate
  is counted in, so the planar fidelity uses the same convention.
* Line-of-action deflection (δ > 0: teeth pressed under the nominal drive), the torsional form

      δ = rb_1 θ_1 − rb_2 θ_2 − e,

  planar form δ += (u_1 − u_2)·n with u the gear centres' in-plane displacements and
  n = (sin α_w, cos α_w) the direction of the force of gear 1 on gear 2 (gear 1 at the origin, gear 2 at
  (a, 0), α_w the operating pressure angle). Force F = k(x) δ + d δ̇ (or the contact-loss law,
  :func:`mbs_models.mesh.mesh_force`), generalized forces Q = −F ∂δ/∂q.
* Mesh phase: ONE tooth-counted variable x = Z_pinion θ_pinion / 2π [cycles] (absolute angle of the pinion
  relative to ground). The wheel's teeth are counted by the same variable: at zero deflection
  Z_wheel θ_wheel = Z_pinion θ_pinion, so a wheel tooth meets the pinion every Z_wheel cycles of x.
  Tooth pair n is in contact for x ∈ [n, n + ε).
* The law is a :class:`mbs_models.mesh_law.MeshLaw` at x = φ (γ = 0): stiffness object, damping,
  contact law and fault modifiers, as for every planetary mesh. Stiffness k(x) [N/m]: the named waveforms
  of :func:`mbs_models.mesh.waveform_stiffness` (rectangular, fourier, smoothed, constant) or a user's law.
  For ε ≤ 2 the law is the planetary stage's (K_min / 2 K_min). For ε > 2 (up to 6, a helical stage's
  ε_α + ε_β) the count of pairs over x ∈ [n, n + ε) is floor(ε) or ceil(ε): k = (floor(ε) − 1) K_min +
  k_ε'(x) with ε' = 1 + ε − floor(ε), mean ε K_min in every case (:func:`pair_stiffness_object`), K_min being
  the pair stiffness k_pair of a helical stage (below).
* Damping, eq. (18) for two gears: d = 2 ζ sqrt(k̄ J_1 J_2 / (rb_1² J_2 + rb_2² J_1)) [N·s/m].
* Transmission error, eq. (17) for two gears: e = e_1 cos(θ_1 − φ_1) + e_2 cos(θ_2 − φ_2) [m].

Helical stages: modelled as an equivalent spur pair of the transverse geometry whose contact ratio is
ε_γ = ε_α + ε_β, with ε_β = b tan β_b / p_bt (b face width, β_b base helix angle, p_bt transverse base
pitch). Its mean stiffness follows the helical mesh's mean contact-line length ε_α b / cos β_b:
k̄ = ε_α K_min / cos β_b (:func:`helical_pair_stiffness`), so each of the ε_γ pairs of the equivalent spur pair
carries k_pair = k̄ / ε_γ; the fluctuation keeps a k_pair step whose duty is frac(ε_γ), which over-estimates the
(in reality smoother) fluctuation of a helical mesh; axial forces and the tilting moments of the helix are not
modelled.
"""
from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass, field
from typing import Any, Callable, ClassVar, Sequence

import numpy as np

from . import geometry
from . import mesh as _mesh
from .mesh_law import MeshLaw, as_stiffness
from .parameters import Bearing, Material, MeshSettings, Shaft, check_pair_face_width
from .validation import (ParameterError, require_choice, require_finite, require_non_negative, require_positive,
                         require_positive_int)

PARALLEL_MEMBERS = ("wheel", "pinion")
MAX_CONTACT_RATIO = 6.0  # a sanity bound: the pair law holds for any ε >= 1


# ----------------------------------------------------------------------------------------------- parameters
@dataclass(frozen=True)
class ParallelGear:
    """One gear of a parallel stage.

    teeth : Z
    inertia : rotational inertia J [kg·m²] of the gear with its shaft
    base_radius : rb [m] (transverse); None = from the stage's module: rb = m_t Z cos α_t / 2
    tip_radius : ra [m]; None = from the module: ra = m_n (Z / (2 cos β) + 1) (standard addendum)
    mass : translational mass [kg] (planar fidelity); None = solid disc 2 J / rb²
    """

    UNITS: ClassVar[dict[str, str]] = {"inertia": "kg*m^2", "base_radius": "m", "tip_radius": "m", "mass": "kg"}

    teeth: int
    inertia: float
    base_radius: float | None = None
    tip_radius: float | None = None
    mass: float | None = None

    def __post_init__(self):
        require_positive_int("teeth", self.teeth)
        require_positive("inertia", self.inertia)
        for name in ("base_radius", "tip_radius", "mass"):
            if getattr(self, name) is not None:
                require_positive(name, getattr(self, name))


@dataclass(frozen=True)
class ParallelTransmissionError:
    """Transmission-error amplitudes [m] and phases [rad] of the two gears (eq. (17) for a pair)."""

    UNITS: ClassVar[dict[str, str]] = {"amplitude_pinion": "m", "amplitude_wheel": "m", "phase_pinion": "rad",
                                       "phase_wheel": "rad"}

    amplitude_pinion: float = 10e-9
    amplitude_wheel: float = 10e-9
    phase_pinion: float = 0.0
    phase_wheel: float = 0.0

    def __post_init__(self):
        require_non_negative("amplitude_pinion", self.amplitude_pinion)
        require_non_negative("amplitude_wheel", self.amplitude_wheel)
        require_finite("phase_pinion", self.phase_pinion)
        require_finite("phase_wheel", self.phase_wheel)


@dataclass(frozen=True)
class ParallelStageParameters:
    """A parallel-axis stage: pinion (fewer teeth) and wheel on parallel shafts.

    pinion, wheel : the gears (base and tip radii given, or derived from ``module``)
    input : the driven-from member, 'wheel' (speed increasing: output = pinion) or 'pinion'
    module : normal module m_n [m]; None = base and tip radii must be given
    reference_pressure_angle : α_n of the basic rack [rad] (used with ``module``)
    helix_angle : β [rad] at the reference circle (0 = spur); see the module text for the equivalent spur pair
    centre_distance : operating centre distance a [m]; None = from ``pressure_angle`` or the standard
        (rb_1 + rb_2)/cos α_t
    pressure_angle : operating transverse pressure angle α_w [rad] (instead of ``centre_distance``)
    material : E, ν and face width b (eq. (23) K_min, and the overlap ratio)
    mesh : stiffness waveform, K_min override, contact ratio override (``contact_ratio_sp`` is the pair's
        total ε; ``contact_ratio_rp`` is not used), contact law, damping ratio
    transmission_error : eq. (17) for the pair
    bearing_pinion, bearing_wheel : the shafts' in-plane bearings (planar fidelity; rigid = a joint)
    output_shaft : an elastic shaft from the output gear to the next element, or None (rigid)
    base_pitch_tolerance : allowed relative difference of the two base pitches
    """

    TYPE: ClassVar[str] = "parallel"
    UNITS: ClassVar[dict[str, str]] = {"module": "m", "reference_pressure_angle": "rad", "helix_angle": "rad",
                                       "centre_distance": "m", "pressure_angle": "rad"}

    pinion: ParallelGear
    wheel: ParallelGear
    input: str = "wheel"
    module: float | None = None
    reference_pressure_angle: float = math.radians(20.0)
    helix_angle: float = 0.0
    centre_distance: float | None = None
    pressure_angle: float | None = None
    material: Material = field(default_factory=Material)
    mesh: MeshSettings = field(default_factory=MeshSettings)
    transmission_error: ParallelTransmissionError = field(default_factory=ParallelTransmissionError)
    bearing_pinion: Bearing = field(default_factory=Bearing)
    bearing_wheel: Bearing = field(default_factory=Bearing)
    output_shaft: Shaft | None = None
    base_pitch_tolerance: float = 1e-3

    def __post_init__(self):
        for name, cls in (("pinion", ParallelGear), ("wheel", ParallelGear), ("material", Material),
                          ("mesh", MeshSettings), ("transmission_error", ParallelTransmissionError),
                          ("bearing_pinion", Bearing), ("bearing_wheel", Bearing)):
            if not isinstance(getattr(self, name), cls):
                raise ParameterError(name, getattr(self, name), f"must be a {cls.__name__}")
        if self.output_shaft is not None and not isinstance(self.output_shaft, Shaft):
            raise ParameterError("output_shaft", self.output_shaft, "must be a Shaft or None")
        require_choice("input", self.input, PARALLEL_MEMBERS)
        if self.pinion.teeth > self.wheel.teeth:
            raise ParameterError("pinion.teeth", self.pinion.teeth,
                                 f"the pinion is the gear with fewer teeth (wheel has {self.wheel.teeth})")
        if self.module is not None:
            require_positive("module", self.module)
        alpha_n = require_finite("reference_pressure_angle", self.reference_pressure_angle)
        if not 0.0 < alpha_n < math.pi / 2:
            raise ParameterError("reference_pressure_angle", self.reference_pressure_angle,
                                 "must be between 0 and 90 deg (in rad)")
        beta = require_finite("helix_angle", self.helix_angle)
        if not 0.0 <= beta < math.radians(45.0):
            raise ParameterError("helix_angle", self.helix_angle, "must be in [0, 45) deg (in rad)")
        if self.centre_distance is not None and self.pressure_angle is not None:
            raise ParameterError("centre_distance", self.centre_distance, "give centre_distance or pressure_angle, not both")
        if self.centre_distance is not None:
            require_positive("centre_distance", self.centre_distance)
        if self.pressure_angle is not None:
            p = require_finite("pressure_angle", self.pressure_angle)
            if not 0.0 < p < math.pi / 2:
                raise ParameterError("pressure_angle", self.pressure_angle, "must be between 0 and 90 deg (in rad)")
        for gear in ("pinion", "wheel"):
            wheel = getattr(self, gear)
            if self.module is None and (wheel.base_radius is None or wheel.tip_radius is None):
                raise ParameterError(f"{gear}.base_radius", wheel.base_radius,
                                     "give the base and tip radii of both gears, or the stage's module")
        require_positive("base_pitch_tolerance", self.base_pitch_tolerance)
        geo = parallel_geometry(self)  # validates the derived geometry
        check_pair_face_width(self.material.face_width, geo.base_radius_pinion, self.pinion.teeth,
                              self.reference_pressure_angle, self.helix_angle)  # plausibility

    @property
    def output(self) -> str:
        return "pinion" if self.input == "wheel" else "wheel"

    def model(self):
        """The stage protocol object (:class:`mbs_models.stage_parallel.ParallelModel`)."""
        from .stage_parallel import ParallelModel
        return ParallelModel(self)


@dataclass(frozen=True)
class ParallelGeometry:
    """Derived geometry of a parallel stage (SI units; computed by :func:`parallel_geometry`)."""

    base_radius_pinion: float  # m
    base_radius_wheel: float
    tip_radius_pinion: float
    tip_radius_wheel: float
    centre_distance: float  # m
    pressure_angle: float  # operating transverse pressure angle α_w [rad]
    base_pitch: float  # transverse base pitch p_bt [m] (the pair's mean)
    transverse_contact_ratio: float  # ε_α, eq. (22)
    overlap_ratio: float  # ε_β = b tan β_b / p_bt
    contact_ratio: float  # ε used by the mesh law (ε_α + ε_β, or the mesh setting's override)
    k_min: float  # N/m: eq. (23), the single-pair stiffness of a spur pair of face width b
    ratio: float  # ω_out / ω_in from teeth
    ratio_base_radii: float  # ω_out / ω_in at zero deflection (rb_in / rb_out)
    base_helix_angle: float = 0.0  # β_b [rad]
    k_pair: float = 0.0  # N/m: the stiffness of one pair of the equivalent spur pair (helical rule below)

    @property
    def mean_stiffness(self) -> float:
        """k̄ = ε k_pair [N/m]: ε_α K_min / cos β_b for a helical pair (total contact-line length rule), ε K_min
        for a spur pair."""
        return self.contact_ratio * self.k_pair


def parallel_geometry(stage: ParallelStageParameters) -> ParallelGeometry:
    """Radii, centre distance, operating pressure angle, ε_α (eq. (22)), ε_β, K_min (eq. (23)) and ratios.

    With a module m_n and helix β: transverse module m_t = m_n / cos β, transverse pressure angle
    α_t = atan(tan α_n / cos β), rb = m_t Z cos α_t / 2, ra = r + m_n; base helix β_b = atan(tan β cos α_t).
    Refuses (ParameterError) base pitches that differ by more than the tolerance, tips not above the base
    circles, a centre distance at or below rb_1 + rb_2, and a contact ratio below 1 or above 3.
    """
    beta = stage.helix_angle
    alpha_t = math.atan(math.tan(stage.reference_pressure_angle) / math.cos(beta))
    radii = {}
    for name in ("pinion", "wheel"):
        gear = getattr(stage, name)
        rb, ra = gear.base_radius, gear.tip_radius
        if stage.module is not None:
            m_t = stage.module / math.cos(beta)
            if rb is None:
                rb = 0.5 * m_t * gear.teeth * math.cos(alpha_t)
            if ra is None:
                ra = 0.5 * m_t * gear.teeth + stage.module
        if ra <= rb:
            raise ParameterError(f"{name}.tip_radius", ra, f"must be greater than the base radius {rb!r} m")
        radii[name] = (rb, ra)
    (rb_p, ra_p), (rb_w, ra_w) = radii["pinion"], radii["wheel"]
    pitch_p = geometry.base_pitch(rb_p, stage.pinion.teeth)
    pitch_w = geometry.base_pitch(rb_w, stage.wheel.teeth)
    if abs(pitch_w / pitch_p - 1.0) > stage.base_pitch_tolerance:
        raise ParameterError("wheel.base_radius", rb_w,
                             f"base pitch 2π rb/Z = {pitch_w * 1e3:.4f} mm differs from the pinion's "
                             f"{pitch_p * 1e3:.4f} mm by more than base_pitch_tolerance = "
                             f"{stage.base_pitch_tolerance:g} (meshing gears must share the base pitch)")
    if stage.centre_distance is not None:
        a = stage.centre_distance
    elif stage.pressure_angle is not None:
        a = (rb_p + rb_w) / math.cos(stage.pressure_angle)
    else:
        a = (rb_p + rb_w) / math.cos(alpha_t)
    if a <= rb_p + rb_w:
        raise ParameterError("centre_distance", a, f"must exceed rb_pinion + rb_wheel = {rb_p + rb_w!r} m "
                             "(the line of action needs cos α = (rb_1 + rb_2)/a < 1)")
    if a >= ra_p + ra_w:
        raise ParameterError("centre_distance", a, f"must be below ra_pinion + ra_wheel = {ra_p + ra_w!r} m "
                             "(the tips must overlap)")
    alpha_w = geometry.pressure_angle_external(rb_p, rb_w, a)
    pitch = 0.5 * (pitch_p + pitch_w)
    eps_alpha = geometry.contact_ratio(ra_p, rb_p, ra_w, rb_w, a, alpha_w, pitch, internal=False)
    beta_b = math.atan(math.tan(beta) * math.cos(alpha_t))
    eps_beta = stage.material.face_width * math.tan(beta_b) / pitch
    eps = stage.mesh.contact_ratio_sp if stage.mesh.contact_ratio_sp is not None else eps_alpha + eps_beta
    if eps_alpha < 1.0:
        raise ParameterError("mesh.contact_ratio", round(eps_alpha, 6),
                             "transverse contact ratio from eq. (22) is below 1: the tip radii are too small for "
                             "continuous contact at this centre distance")
    if eps > MAX_CONTACT_RATIO:
        raise ParameterError("mesh.contact_ratio", round(eps, 6),
                             f"total contact ratio ε_α + ε_β above {MAX_CONTACT_RATIO:g}: the equivalent spur "
                             "pair's stiffness law (docs/model.md section 10) is not meant for it")
    material = stage.material
    k_min = stage.mesh.k_min if stage.mesh.k_min is not None else geometry.hertzian_min_mesh_stiffness(
        material.youngs_modulus, material.poisson_ratio, material.face_width)
    z_in = stage.wheel.teeth if stage.input == "wheel" else stage.pinion.teeth
    z_out = stage.pinion.teeth if stage.input == "wheel" else stage.wheel.teeth
    rb_in, rb_out = (rb_w, rb_p) if stage.input == "wheel" else (rb_p, rb_w)
    return ParallelGeometry(rb_p, rb_w, ra_p, ra_w, a, alpha_w, pitch, eps_alpha, eps_beta, eps, k_min,
                            z_in / z_out, rb_in / rb_out, beta_b,
                            # a contact ratio given by the mesh settings keeps K_min per pair
                            helical_pair_stiffness(k_min, eps_alpha, eps, beta_b
                                                   if stage.mesh.contact_ratio_sp is None else 0.0))


def helical_pair_stiffness(k_min: float, transverse_contact_ratio: float, contact_ratio: float,
                           base_helix_angle: float) -> float:
    """The stiffness of one pair [N/m] of the equivalent spur pair that stands for a helical mesh.

    A helical mesh has on average ε_α pairs in contact, each along a contact line b / cos β_b long (b the face
    width, β_b the base helix angle), so its mean contact-line length is ε_α b / cos β_b against ε_α b for the
    spur pair of the same transverse geometry. With a stiffness per unit contact length c' = K_min / b
    (eq. (23)), the mean mesh stiffness is

        k̄ = ε_α K_min / cos β_b.

    The equivalent spur pair counts ε_γ = ε_α + ε_β pairs (``contact_ratio``), so each of them has
    k_pair = k̄ / ε_γ = K_min ε_α / (ε_γ cos β_b); a spur pair (β_b = 0, ε_γ = ε_α) keeps k_pair = K_min.
    ISO 6336-1's c_γα = c' (0.75 ε_α + 0.25) is within 10 % of this for ε_α = 1.4 - 1.8 (docs/model.md
    section 10.2 gives both for the GRC stages). A contact ratio given by the mesh settings keeps K_min per pair.
    """
    if base_helix_angle == 0.0 or contact_ratio == 0.0:
        return float(k_min)
    return float(k_min) * transverse_contact_ratio / (contact_ratio * math.cos(base_helix_angle))


# ----------------------------------------------------------------------------------------------- mesh law
@dataclass(frozen=True)
class ManyPairStiffness:
    """Stiffness object (:mod:`mbs_models.mesh_law` protocol) of a pair with 2 < ε: k(x) = offset + inner(x),
    inner the named waveform with ε' = 1 + ε − floor(ε), offset = (floor(ε) − 1) K_min [N/m]."""

    inner: Any
    offset: float

    @property
    def mean(self) -> float:
        return float(self.inner.mean) + self.offset

    def __call__(self, x):
        return self.offset + self.inner(x)

    def scalar(self) -> Callable[[float], float]:
        inner, offset = self.inner.scalar(), self.offset
        return lambda x: offset + inner(x)

    def description(self) -> dict | None:
        """The inner waveform's description with its levels raised by ``offset`` (None for 'smoothed', whose
        description has no level to raise)."""
        d = self.inner.description()
        if d is None:
            return None
        d = dict(d)
        kind = d.get("kind")
        if kind == "fourier":
            d["mean"] = d["mean"] + self.offset
        elif kind == "rectangular":
            d["low"], d["high"] = d["low"] + self.offset, d["high"] + self.offset
        elif kind == "constant":
            d["value"] = d["value"] + self.offset
        elif kind == "table":
            d["values"] = [v + self.offset for v in d["values"]]
        else:
            return None
        return d


def pair_stiffness_object(waveform: str, k_min: float, contact_ratio: float, harmonics: int = 10,
                          smoothing: float = 0.05):
    """The stiffness object of a pair with contact ratio 1 <= ε <= 6 (mbs_models.mesh_law protocol).

    Pairs n are in contact for x ∈ [n, n + ε): floor(ε) pairs, plus one while frac(x) < ε − floor(ε).
    k(x) = (floor(ε) − 1) K_min + k_ε'(x), k_ε' the named waveform (:func:`mbs_models.mesh.waveform_stiffness`)
    with ε' = 1 + ε − floor(ε) ∈ [1, 2); mean ε K_min. ε ≤ 2 gives exactly the planetary meshes' law.
    """
    eps = float(contact_ratio)
    if not 1.0 <= eps <= MAX_CONTACT_RATIO:
        raise ParameterError("contact_ratio", contact_ratio, f"must be in [1, {MAX_CONTACT_RATIO:g}]")
    if eps <= 2.0:
        return _mesh.waveform_stiffness(waveform, k_min, eps, harmonics, smoothing)
    whole = math.floor(eps)
    return ManyPairStiffness(_mesh.waveform_stiffness(waveform, k_min, 1.0 + eps - whole, harmonics, smoothing),
                             (whole - 1) * float(k_min))


def pair_stiffness_function(waveform: str, k_min: float, contact_ratio: float, harmonics: int = 10,
                            smoothing: float = 0.05) -> Callable[[float], float]:
    """Float closure k(x) [N/m] of :func:`pair_stiffness_object`."""
    return pair_stiffness_object(waveform, k_min, contact_ratio, harmonics, smoothing).scalar()


def pair_stiffness(x, waveform: str, k_min: float, contact_ratio: float, harmonics: int = 10,
                   smoothing: float = 0.05) -> np.ndarray:
    """Array form of :func:`pair_stiffness_object` [N/m]."""
    return pair_stiffness_object(waveform, k_min, contact_ratio, harmonics, smoothing)(np.asarray(x, dtype=float))


def pair_damping(damping_ratio: float, mean_stiffness: float, inertia_1: float, inertia_2: float,
                 base_radius_1: float, base_radius_2: float) -> float:
    """Mesh damping of a pair [N·s/m], eq. (18) for two gears: d = 2 ζ sqrt(k̄ J_1 J_2 / (rb_1² J_2 + rb_2² J_1))."""
    return _mesh.mesh_damping_sun_planet(damping_ratio, mean_stiffness, inertia_1, inertia_2, base_radius_1,
                                         base_radius_2)


@dataclass(frozen=True)
class ParallelMeshLaw:
    """Every constant of a parallel stage's mesh law (SI), shared by the connector and the post-processing.

    Index 1 = input gear, 2 = output gear. ``mesh`` is the pair's :class:`~mbs_models.mesh_law.MeshLaw`
    (stiffness object, damping, contact law and fault modifiers, at x = φ, γ = 0): the same law object as the
    planetary meshes, so a fault modifier applies to a parallel stage as to any mesh. ``pinion_is_input``
    says which gear the phase φ = Z_pinion θ_pinion / 2π counts.
    """

    rb_1: float
    rb_2: float
    teeth_1: int
    teeth_2: int
    teeth_pinion: int
    pinion_is_input: bool
    mesh: MeshLaw
    te_amplitudes: tuple[float, float]  # (input, output) [m]
    te_phases: tuple[float, float]
    centre_distance: float
    pressure_angle: float
    waveform: str = "fourier"
    contact_ratio: float = 1.0
    k_min: float = 0.0

    @property
    def mean_stiffness(self) -> float:
        """k̄ = ε K_min [N/m] (the healthy law's mean)."""
        return self.mesh.mean_stiffness

    def rounding_floor_per_rad(self) -> float:
        """How the rounding of absolute angles shows in the mesh force [N per rad of angle]: one mesh,
        k̄ (rb_1 + rb_2) 2⁻⁵² (:func:`mbs_models.kinematics.absolute_angle_newton_tolerance`)."""
        return self.mean_stiffness * (self.rb_1 + self.rb_2) * 2.0 ** -52

    @property
    def damping(self) -> float:
        return self.mesh.damping

    @property
    def contact_law(self) -> str:
        return self.mesh.contact_law

    def phase(self, theta_1, theta_2):
        """Mesh phase φ = Z_pinion θ_pinion / 2π [cycles] (absolute pinion angle)."""
        return self.teeth_pinion * (theta_1 if self.pinion_is_input else theta_2) / (2.0 * math.pi)

    def phase_rate(self, omega_1, omega_2):
        """dφ/dt = Z_pinion ω_pinion / 2π [cycles/s]."""
        return self.teeth_pinion * (omega_1 if self.pinion_is_input else omega_2) / (2.0 * math.pi)

    def with_modifiers(self, *modifiers) -> "ParallelMeshLaw":
        """The same pair with fault modifiers on its mesh (:mod:`mbs_models.mesh_law`). Pair n of the phase
        φ = Z_pinion θ_pinion/2π is pinion tooth n mod Z_pinion and wheel tooth n mod Z_wheel: a cracked pinion
        tooth n_f is a pulse of period Z_pinion, offset n_f, width ε; a wheel tooth one of period Z_wheel."""
        return dataclasses.replace(self, mesh=self.mesh.with_modifiers(*modifiers))

    def description(self) -> dict[str, Any] | None:
        """Plain-data description of the pair's law (for kernels), None with a user's stiffness callable."""
        mesh = self.mesh.description()
        if mesh is None:
            return None
        return {"kind": "parallel", "rb": [self.rb_1, self.rb_2], "teeth": [self.teeth_1, self.teeth_2],
                "phase": {"teeth_pinion": self.teeth_pinion, "pinion_is_input": self.pinion_is_input},
                "mesh": mesh, "te": {"amplitudes": list(self.te_amplitudes), "phases": list(self.te_phases)},
                "alpha": self.pressure_angle, "centre_distance": self.centre_distance}


def parallel_inertias(stage: ParallelStageParameters) -> tuple[float, float]:
    """(J_input, J_output) [kg·m²]."""
    return ((stage.wheel.inertia, stage.pinion.inertia) if stage.input == "wheel"
            else (stage.pinion.inertia, stage.wheel.inertia))


def resolve_parallel_law(stage: ParallelStageParameters, input_extra_inertia: float = 0.0,
                         output_extra_inertia: float = 0.0, waveform: str | None = None,
                         transmission_error: bool = True, damping: bool = True, stiffness=None,
                         modifiers: Sequence = ()) -> ParallelMeshLaw:
    """The pair's law from the parameters: stiffness waveform, ε, K_min, damping (18), TE (17), faults.

    ``*_extra_inertia`` [kg·m²] is what else turns with a gear (for eq. (18) only). ``stiffness``: a user's
    law (callable k(x) or stiffness object) instead of the named waveform; ``modifiers``: fault modifiers of
    :mod:`mbs_models.mesh_law` (objects or description dicts) on the pair's mesh."""
    geo = parallel_geometry(stage)
    waveform = require_choice("waveform", waveform if waveform is not None else stage.mesh.waveform, _mesh.WAVEFORMS)
    j1, j2 = parallel_inertias(stage)
    j1, j2 = j1 + input_extra_inertia, j2 + output_extra_inertia
    wheel_in = stage.input == "wheel"
    rb1, rb2 = ((geo.base_radius_wheel, geo.base_radius_pinion) if wheel_in
                else (geo.base_radius_pinion, geo.base_radius_wheel))
    z1, z2 = ((stage.wheel.teeth, stage.pinion.teeth) if wheel_in else (stage.pinion.teeth, stage.wheel.teeth))
    te = stage.transmission_error
    amps = (te.amplitude_wheel, te.amplitude_pinion) if wheel_in else (te.amplitude_pinion, te.amplitude_wheel)
    phases = (te.phase_wheel, te.phase_pinion) if wheel_in else (te.phase_pinion, te.phase_wheel)
    if stiffness is None:
        k = pair_stiffness_object(waveform, geo.k_pair, geo.contact_ratio, stage.mesh.harmonics, stage.mesh.smoothing)
    else:
        k, waveform = as_stiffness(stiffness), "user"
    d = pair_damping(stage.mesh.damping_ratio, k.mean, j1, j2, rb1, rb2) if damping else 0.0
    mesh = MeshLaw(k, 0.0, d, stage.mesh.contact_law, tuple(modifiers))
    return ParallelMeshLaw(
        rb_1=rb1, rb_2=rb2, teeth_1=z1, teeth_2=z2, teeth_pinion=stage.pinion.teeth, pinion_is_input=not wheel_in,
        mesh=mesh, te_amplitudes=amps if transmission_error else (0.0, 0.0), te_phases=phases,
        centre_distance=geo.centre_distance, pressure_angle=geo.pressure_angle, waveform=waveform,
        contact_ratio=geo.contact_ratio, k_min=geo.k_pair)


def pair_deflection(law: ParallelMeshLaw, theta_1, theta_2, u_1=(0.0, 0.0), u_2=(0.0, 0.0)):
    """Geometric deflection [m] without TE: δ = rb_1 θ_1 − rb_2 θ_2 + (u_1 − u_2)·(sin α_w, cos α_w)."""
    s, c = math.sin(law.pressure_angle), math.cos(law.pressure_angle)
    return (law.rb_1 * np.asarray(theta_1) - law.rb_2 * np.asarray(theta_2)
            + (np.asarray(u_1[0]) - np.asarray(u_2[0])) * s + (np.asarray(u_1[1]) - np.asarray(u_2[1])) * c)


def pair_transmission_error(law: ParallelMeshLaw, theta_1, theta_2, omega_1=0.0, omega_2=0.0, cos=np.cos, sin=np.sin):
    """TE e [m] and its rate ė [m/s] of the pair, eq. (17): e = e_1 cos(θ_1 − φ_1) + e_2 cos(θ_2 − φ_2)
    (without the fault modifiers' TE, which :meth:`MeshLaw.te` adds)."""
    (e1, e2), (p1, p2) = law.te_amplitudes, law.te_phases
    a1, a2 = theta_1 - p1, theta_2 - p2
    return e1 * cos(a1) + e2 * cos(a2), -e1 * sin(a1) * omega_1 - e2 * sin(a2) * omega_2


def pair_history(law: ParallelMeshLaw, theta_1, theta_2, omega_1, omega_2, u=None, v=None) -> dict[str, np.ndarray]:
    """Deflection δ − e [m], stiffness [N/m] and force [N] of the pair over a record (absolute angles [rad],
    speeds [rad/s]; planar: u = (x1, y1, x2, y2), v their rates). The solver's law (its MeshLaw, with the
    modifiers), vectorised."""
    th1, th2, w1, w2 = (np.asarray(a, dtype=float) for a in (theta_1, theta_2, omega_1, omega_2))
    if u is None:
        d = pair_deflection(law, th1, th2)
        dv = pair_deflection(law, w1, w2)
    else:
        d = pair_deflection(law, th1, th2, u[0:2], u[2:4])
        dv = pair_deflection(law, w1, w2, v[0:2], v[2:4])
    e, ed = pair_transmission_error(law, th1, th2, w1, w2)
    x = law.phase(th1, th2)
    extra, slope = law.mesh.te(x)
    d, dv = d - e - extra, dv - ed - slope * law.phase_rate(w1, w2)
    k = law.mesh.stiffness_at(x)
    return {"deflection": d, "stiffness": k, "force": law.mesh.force(k, d, dv)}


# ----------------------------------------------------------------------------------------------- static state
def parallel_speeds(stage: ParallelStageParameters, input_speed: float) -> tuple[float, float]:
    """(ω_in, ω_out) [rad/s] at zero deflection: ω_out = ω_in rb_in / rb_out (base-radius kinematics)."""
    geo = parallel_geometry(stage)
    return input_speed, input_speed * geo.ratio_base_radii


def parallel_static_state(stage: ParallelStageParameters, input_torque: float) -> dict[str, float]:
    """Static mesh force F = T_in / rb_in [N], deflection δ = F / k̄ [m] and output torque T_in rb_out / rb_in
    [N·m] (delivered to the next element) of a torque T_in on the input gear."""
    law = resolve_parallel_law(stage)
    force = input_torque / law.rb_1
    return {"force_N": force, "deflection_m": force / law.mean_stiffness, "output_torque_Nm": force * law.rb_2}


def parallel_lines(stage: ParallelStageParameters, input_speed: float, output_speed: float | None = None,
                   prefix: str = "", group: str = "stage") -> list:
    """The stage's characteristic lines (as coupling.lines.LineSpec-shaped tuples (name, Hz, group, sidebands)):
    shaft rotations f_in, f_out, mesh f_m = Z_in f_in (= Z_out f_out), 2f_m, 3f_m."""
    if output_speed is None:
        output_speed = parallel_speeds(stage, input_speed)[1]
    z_in = stage.wheel.teeth if stage.input == "wheel" else stage.pinion.teeth
    f_in, f_out = abs(input_speed) / (2 * math.pi), abs(output_speed) / (2 * math.pi)
    f_m = z_in * f_in
    return [(f"{prefix}f_in", f_in, group, True), (f"{prefix}f_out", f_out, group, True),
            (f"{prefix}f_m", f_m, group, True), (f"{prefix}2f_m", 2 * f_m, group, False),
            (f"{prefix}3f_m", 3 * f_m, group, False)]


def parallel_mesh_frequency(stage: ParallelStageParameters, input_speed: float) -> float:
    """f_m = Z_in ω_in / 2π [Hz]."""
    z_in = stage.wheel.teeth if stage.input == "wheel" else stage.pinion.teeth
    return z_in * abs(input_speed) / (2.0 * math.pi)
