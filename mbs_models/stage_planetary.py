"""The planetary stage as a stage type of a gearbox chain (docs/model.md sections 3 and 10).

:class:`PlanetaryStageSpec` is a stage's parameters (a :class:`~mbs_models.parameters.GearboxParameters` with
the members that carry the power in and out; ring fixed). :class:`PlanetaryModel` answers the stage protocol
of :mod:`mbs_models.gearbox` for it: kinematics, static state, the Exudyn build (:mod:`mbs_models.stage`),
the record's series and lines, the time-step need, the diagnosis of a failed step and what a tooth fault
touches. Everything that depends on a stage being planetary lives here.
"""
from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any, ClassVar

import numpy as np

from .kinematics import (characteristic_frequencies, planet_speed_absolute, static_mesh_force,
                         sun_speed_from_carrier)
from .lines import LineSpec
from .parameters import GearboxParameters, Shaft, stage_geometry, stage_inertia
from .validation import ParameterError

PLANETARY_ARRANGEMENTS = (("carrier", "sun"), ("sun", "carrier"))
_COLUMN = {"sun": 0, "carrier": 1}  # coordinate columns of the stage's items (mbs_models.stage)


@dataclass(frozen=True)
class PlanetaryStageSpec:
    """A planetary stage in a chain: the stage's parameters and which members carry the power in and out
    (ring fixed). 'carrier' → 'sun' (speed increasing, the default) or 'sun' → 'carrier' (reducing; the
    torsional sign convention then gives negative mesh deflections under load, so it needs the linear
    contact law)."""

    TYPE: ClassVar[str] = "planetary"
    # the [[gearbox.stages]] entry holds the keys of this field's table itself (and the members' keys)
    CONFIG_FIELD: ClassVar[str] = "gearbox"
    gearbox: GearboxParameters
    input: str = "carrier"
    output: str = "sun"

    def __post_init__(self):
        if not isinstance(self.gearbox, GearboxParameters):
            raise ParameterError("gearbox", self.gearbox, "must be a GearboxParameters")
        if (self.input, self.output) not in PLANETARY_ARRANGEMENTS:
            raise ParameterError("input", f"{self.input} -> {self.output}",
                                 "a planetary stage with fixed ring runs carrier -> sun or sun -> carrier")
        if self.input == "sun" and self.gearbox.mesh.contact_law != "linear":
            raise ParameterError("mesh.contact_law", self.gearbox.mesh.contact_law,
                                 "a sun-driven stage needs the 'linear' law (its deflections are negative)")

    @property
    def output_shaft(self) -> Shaft | None:
        return self.gearbox.output_shaft

    def model(self) -> "PlanetaryModel":
        """The stage protocol object (:mod:`mbs_models.gearbox`)."""
        return PlanetaryModel(self)


class PlanetaryModel:
    """The stage protocol for a planetary stage (its builder is :func:`mbs_models.stage.add_planetary_stage`)."""

    TYPE = "planetary"
    attaches = True  # torsional: the input member can sit on the previous output node

    def __init__(self, spec: PlanetaryStageSpec):
        self.spec = spec
        self.gb = spec.gearbox

    # --------------------------------------------------------------------------- kinematics and statics
    @property
    def ratio(self) -> float:
        """ω_out/ω_in from the teeth: 1 + Z_r/Z_s carrier → sun, its inverse sun → carrier (eq. (11))."""
        r = 1.0 + self.gb.ring.teeth / self.gb.sun.teeth
        return r if self.spec.input == "carrier" else 1.0 / r

    @property
    def kinematic_ratio(self) -> float:
        """ω_out/ω_in at zero deflection (base radii: 1 + rb_r/rb_s)."""
        r = sun_speed_from_carrier(self.gb, 1.0)
        return r if self.spec.input == "carrier" else 1.0 / r

    def carrier_speed(self, input_speed: float) -> float:
        return input_speed if self.spec.input == "carrier" else input_speed * self.kinematic_ratio

    def carrier_torque(self, input_torque: float) -> float:
        """The carrier torque [N·m] of the stage's static state (drive direction positive): T_in for a
        carrier input; −T_in (rb_s + rb_r)/rb_s for a sun input (the carrier is the loaded member)."""
        if self.spec.input == "carrier":
            return input_torque
        return -input_torque * sun_speed_from_carrier(self.gb, 1.0)

    def member_speeds(self, input_speed: float) -> dict[str, float]:
        """Rigid-motion speeds [rad/s]: sun, carrier, planet (absolute)."""
        wc = self.carrier_speed(input_speed)
        return {"sun": sun_speed_from_carrier(self.gb, wc), "carrier": wc, "planet": planet_speed_absolute(self.gb, wc)}

    @property
    def mesh_settings(self):
        """The stage's mesh settings (waveform, harmonics, smoothing, contact law, ...)."""
        return self.gb.mesh

    def scaled_mesh_stiffness(self, factor: float) -> PlanetaryStageSpec:
        """The stage with the single-pair stiffness of both meshes, K_min,sp and K_min,rp [N/m], times ``factor``
        (the linearised excitation of :mod:`mbs_models.step_accuracy`)."""
        import dataclasses
        geo = stage_geometry(self.gb)
        mesh = dataclasses.replace(self.gb.mesh, k_min=None, mean_stiffness_sp=None, mean_stiffness_rp=None,
                                   k_min_sp=geo.k_min_sp * factor, k_min_rp=geo.k_min_rp * factor)
        return dataclasses.replace(self.spec, gearbox=dataclasses.replace(self.gb, mesh=mesh))

    def static_state(self, input_speed: float, input_torque: float) -> dict[str, Any]:
        """Speeds [rad/s], torques [N·m] (T_out = T_in / kinematic ratio), the static mesh force per planet
        F = T_c/(N (rb_s + rb_r)) [N] and the deflections F/k̄ [m] (docs/model.md section 3)."""
        law_k = stage_inertia(self.gb)
        tc = self.carrier_torque(input_torque)
        force = static_mesh_force(self.gb, tc)
        speeds = self.member_speeds(input_speed)
        return {"type": "planetary", "input": self.spec.input, "output": self.spec.output,
                "input_speed_rad_s": input_speed, "output_speed_rad_s": speeds[self.spec.output],
                "input_torque_Nm": input_torque, "output_torque_Nm": input_torque / self.kinematic_ratio,
                "mesh_force_N": force, "deflection_sp_m": force / law_k.mean_stiffness_sp,
                "deflection_rp_m": force / law_k.mean_stiffness_rp, "speeds_rad_s": speeds}

    def mesh_frequency(self, input_speed: float) -> float:
        """f_m = Z_r |ω_c| / 2π [Hz] (eq. (25), ring fixed)."""
        return self.gb.ring.teeth * abs(self.carrier_speed(input_speed)) / (2.0 * math.pi)

    def describe(self, state: dict[str, Any]) -> dict[str, Any]:
        """The stage's entry of :func:`mbs_models.gearbox.describe_chain` beyond the common keys."""
        geo = stage_geometry(self.gb)
        return {"teeth": [self.gb.sun.teeth, self.gb.planet.teeth, self.gb.ring.teeth],
                "number_of_planets": self.gb.number_of_planets,
                "contact_ratio_sp": geo.contact_ratio_sp, "contact_ratio_rp": geo.contact_ratio_rp,
                "deflection_sp_m": state["deflection_sp_m"], "deflection_rp_m": state["deflection_rp_m"],
                "f_p_hz": abs(state["speeds_rad_s"]["planet"]) / (2 * math.pi)}

    def check_time_step(self, step: float, input_speed: float, waveform: str | None = None,
                        steps_per_period: float | None = None) -> float:
        """The stage's time-step need (:func:`mbs_models.kinematics.check_time_step`): h_max [s]; refuses a
        coarser ``step``."""
        from .kinematics import STEPS_PER_HARMONIC_PERIOD, check_time_step
        return check_time_step(self.gb, step, self.carrier_speed(input_speed), waveform=waveform,
                               steps_per_period=steps_per_period or STEPS_PER_HARMONIC_PERIOD)

    # --------------------------------------------------------------------------- the Exudyn build
    def add_to(self, mbs, ground: tuple[int, int], input_node: int | None, input_speed: float, input_torque: float,
               fidelity: str = "torsional", output_extra_inertia: float = 0.0, modifiers: dict | None = None,
               **options):
        """Add the stage to ``mbs`` on the shared ``ground`` (:func:`mbs_models.stage.add_planetary_stage`),
        started at ``input_speed`` [rad/s] with the static deflections of ``input_torque`` [N·m] on the input
        member; ``output_extra_inertia`` [kg·m²] is lumped into the output member. ``input_node`` (torsional): the
        previous output's node, which the input member then sits on. ``options``: waveform, transmission_error,
        damping, node_sensors, name, reference_motion, analytic_jacobian, kernels, stiffness."""
        from .stage import add_planetary_stage
        if modifiers is not None and not (isinstance(modifiers, dict) and all(
                isinstance(k, tuple) and len(k) == 2 and k[1] in ("sp", "rp") for k in modifiers)):
            raise ParameterError("modifiers", modifiers, "a planetary stage takes {(planet, 'sp'|'rp'): [modifiers]}")
        out_sun = self.spec.output == "sun"
        return add_planetary_stage(
            mbs, self.gb, fidelity=fidelity, sun_extra_inertia=output_extra_inertia if out_sun else 0.0,
            carrier_extra_inertia=0.0 if out_sun else output_extra_inertia,
            initial_carrier_speed=self.carrier_speed(input_speed), preload_carrier_torque=self.carrier_torque(input_torque),
            mesh_sensors="none", ground=ground, modifiers=modifiers or None, input_node=input_node,
            input_member=self.spec.input, **options)

    def ports(self, items) -> tuple[int, int, int, int]:
        """(input node, input marker, output node, output marker) of the stage's items."""
        nodes = {"sun": (items.node_sun, items.marker_sun), "carrier": (items.node_carrier, items.marker_carrier)}
        return (*nodes[self.spec.input], *nodes[self.spec.output])

    def end_columns(self) -> tuple[int, int]:
        """The input's and the output's column in :meth:`member_names` (and ``items.coordinates``)."""
        return _COLUMN[self.spec.input], _COLUMN[self.spec.output]

    def rigidly_supported(self) -> bool:
        """Whether every support is rigid (sun, carrier and ring bearings and the planet pins): the planar
        model then carries no translation (:func:`mbs_models.planar.planar_model`)."""
        s = self.gb.supports
        return all(b.rigid for b in (s.sun, s.carrier, s.planet, s.ring))

    def planar_members(self) -> list[str]:
        """The members of the full planar model, each with x, y, θ (the ring when it is a body)."""
        ring = [] if self.gb.supports.ring_fixed else ["ring"]
        return ["sun", "carrier"] + [f"planet{i}" for i in range(self.gb.number_of_planets)] + ring

    def member_names(self, items) -> list[str]:
        """The members in coordinate order (the ring last, when it turns)."""
        ring = ["ring"] if items.node_ring is not None else []
        return ["sun", "carrier"] + [f"planet{i}" for i in range(len(items.node_planets))] + ring

    def member_nodes(self, items) -> tuple[int, ...]:
        """The members' nodes in :meth:`member_names` order."""
        return items.coordinate_nodes

    def reference_speed(self, items, end: str) -> float:
        """Ω [rad/s] of the ``end`` ('input' or 'output') member's reference motion (0 without one)."""
        ref = items.reference_speeds
        if not ref:
            return 0.0
        return ref[self.end_columns()[0 if end == "input" else 1]]

    def shift(self, mbs, items, delta_in: float) -> None:
        """Turn a freshly built stage by a rigid kinematic motion: Δ [rad] on the input member and the
        members' speed ratios times Δ on the others (the mesh deflections do not change)."""
        if delta_in == 0.0:
            return
        per_input = self.member_speeds(1.0)
        nodes = [(items.node_sun, per_input["sun"]), (items.node_carrier, per_input["carrier"])]
        nodes += [(nd, per_input["planet"]) for nd in items.node_planets]
        for node, factor in nodes:
            q = list(mbs.GetNodeParameter(node, "initialCoordinates"))
            q[-1] += factor * delta_in
            mbs.SetNodeParameter(node, "initialCoordinates", q)

    def can_fuse_output_torque(self, items) -> bool:
        """Whether :meth:`fuse_output_torque` can carry the generator's torque: the output member is the sun of
        a torsional stage with the grouped connector, or of a planar stage on generated kernels."""
        if self.spec.output != "sun" or items.connector != "grouped":
            return False
        return items.fidelity == "torsional" or items.extra.get("kernels") is not None

    def fuse_output_torque(self, mbs, items, torque, torque_description: dict | None, flux_node: int | None) -> None:
        """Apply the generator's T_em inside the stage's mesh connector call (:func:`mbs_models.stage.add_sun_torque`;
        on the kernel path as part of the generated kernel)."""
        from .stage import add_sun_torque
        on_kernels = items.extra.get("kernels") is not None
        add_sun_torque(mbs, items, torque, torque_description if on_kernels else None, flux_node)

    def can_carry_fluxes(self, items) -> bool:
        """Whether :meth:`carry_fluxes` can put the generator's fluxes into this stage's mesh kernel: the output
        member is the sun, the grouped connector runs generated kernels (torsional or planar)."""
        return self.spec.output == "sun" and items.connector == "grouped" and items.extra.get("kernels") is not None

    def carry_fluxes(self, mbs, items, generator) -> None:
        """The generator's fluxes, T_em and eq. (6) in the stage's one mesh kernel
        (:func:`mbs_models.stage.attach_flux_form`; ``generator``: coupling.generator's GeneratorItems)."""
        from .stage import attach_flux_form
        attach_flux_form(mbs, items, generator.torque_description, generator.flux_node, generator.rotor_voltage,
                         hook=generator.step_hook, flux_state=getattr(generator, "flux_state", None))

    def last_call(self, items):
        """The connector's record of its last call [t, q, q_t] (kernel path), or None."""
        return items.extra.get("last_call") if items.extra.get("kernels") is not None else None

    def kernel_backend(self, items) -> str:
        kernels = items.extra.get("kernels")
        return "none" if kernels is None else kernels.backend

    def add_record_sensors(self, mbs, items) -> dict:
        """Sensors a run records beyond the node sensors: none. The elastic bearings' forces and deflections
        come from the node sensors after the run (:func:`mbs_models.planar.bearing_series`): a sensor on each
        bearing connector, stored every step, cost examples/planar_bearings.toml's planar run about 5.7 µs a
        step (benchmarks/bench_stage.py --planar-split, docs/model.md section 3.9)."""
        return {}

    # --------------------------------------------------------------------------- the record
    def mean_speeds(self, items, mbs, start: int = 0) -> dict[str, float]:
        """Mean speeds [rad/s] over samples start..end from the angles: {'input', 'output', 'planet', and
        each member's by name}."""
        t, q, _ = items.coordinates(mbs)
        w = (q[-1] - q[start]) / (t[-1] - t[start])
        n = self.gb.number_of_planets
        cols = self.end_columns()
        out = {"input": float(w[cols[0]]), "output": float(w[cols[1]]), "planet": float(np.mean(w[2:2 + n]))}
        out.update({name: float(w[k]) for k, name in enumerate(self.member_names(items))})
        return out

    def frequencies(self, speeds: dict[str, float]):
        """Eq. (25) at the mean speeds [rad/s] (:func:`mbs_models.kinematics.characteristic_frequencies`): by
        member name, or the 'input'/'output' ends (a planet's speed then from kinematics if not given)."""
        by_member = {self.spec.input: speeds.get("input"), self.spec.output: speeds.get("output")}
        sun = speeds.get("sun", by_member["sun"])
        carrier = speeds.get("carrier", by_member["carrier"])
        return characteristic_frequencies(self.gb, sun, carrier, speeds.get("planet"))

    def rigid_speeds(self, input_speed: float) -> dict[str, float]:
        """:meth:`mean_speeds`' keys at the rigid motion of ``input_speed`` [rad/s]."""
        s = self.member_speeds(input_speed)
        return {"input": input_speed, "output": s[self.spec.output], **s}

    def lines(self, speeds: dict[str, float], prefix: str = "", group: str = "stage", first: bool = True,
              alone: bool = False) -> list[LineSpec]:
        """The stage's torque lines at the mean ``speeds`` (:meth:`mean_speeds` keys, [rad/s]).

        Alone in the gearbox (the paper's case) the names of eq. (25): f_sg (sun), f_p (planet), f_m, 2f_m,
        3f_m. In a chain: f_in (first stage only), f_out, f_p, f_m, 2f_m, 3f_m, named with ``prefix``."""
        from .lines import planetary_stage_lines, prefixed
        freqs = self.frequencies(speeds)
        if alone and self.spec.input == "carrier":
            return planetary_stage_lines(freqs, prefix, group)
        two_pi = 2.0 * math.pi
        out = [LineSpec("f_in", abs(speeds["input"]) / two_pi, group)] if first else []
        out += [LineSpec("f_out", abs(speeds["output"]) / two_pi, group), LineSpec("f_p", freqs.f_p, group),
                LineSpec("f_m", freqs.f_m, group), LineSpec("2f_m", 2 * freqs.f_m, group, False),
                LineSpec("3f_m", 3 * freqs.f_m, group, False)]
        return prefixed(out, prefix)

    def record(self, mbs, items, first: int, bearing_sensors: dict | None = None) -> tuple[dict, dict]:
        """The stage's series over the whole run at the solver's rate and its record metadata.

        Series [SI]: ``theta_<member>``, ``omega_<member>`` (absolute), ``delta_sp<i>``, ``delta_rp<i>``
        (δ − e [m]), ``F_sp<i>``, ``F_rp<i>`` [N], the elastic bearings' ``F_bearing_<member>_x`` ... (from the
        node coordinates: :func:`mbs_models.planar.bearing_series`; ``bearing_sensors`` is not read), in a planar
        run of a rigidly supported stage the supports' reactions ``F_reaction_<member>_x`` ...
        (:func:`mbs_models.planar.rigid_support_reactions`) and the
        meshes' damping power ``P_mesh_damping`` = Σ c δ̇² [W] (with elastic bearings). Metadata over the record
        (solver samples ``first`` ..): min and mean mesh forces, each planet's share of the load and the
        load-sharing factor (:func:`load_sharing`)."""
        t, angles, speeds = items.coordinates(mbs)
        history = items.mesh_history(mbs)
        series: dict[str, np.ndarray] = {}
        for k, name in enumerate(self.member_names(items)):
            series[f"theta_{name}"], series[f"omega_{name}"] = angles[:, k], speeds[:, k]
        n = len(items.node_planets)
        for i in range(n):
            series[f"delta_sp{i}"] = history.deflection_sp[:, i]
            series[f"delta_rp{i}"] = history.deflection_rp[:, i]
            series[f"F_sp{i}"] = history.force_sp[:, i]
            series[f"F_rp{i}"] = history.force_rp[:, i]
        bearings = {}
        if items.fidelity == "planar":  # every elastic bearing's k d + c ḋ from the node coordinates
            from .planar import bearing_series
            _, q, v = items.node_states(mbs)
            bearings = bearing_series(self.gb, q, v)
        series.update(bearings)
        reactions = {}
        if items.extra.get("planar_run") and self.rigidly_supported():  # its rigid supports' reactions
            from .planar import rigid_support_reactions
            reactions = rigid_support_reactions(self.gb, items.law, t, angles, speeds, history.force_sp,
                                                history.force_rp)
            series.update(reactions)
        if bearings:
            law = items.law
            series["P_mesh_damping"] = (
                np.sum(law.damping_sp * history.deflection_rate_sp ** 2 * (history.force_sp != 0.0), axis=1)
                + np.sum(law.damping_rp * history.deflection_rate_rp ** 2 * (history.force_rp != 0.0), axis=1))
        rec = slice(first, None)
        # load sharing from the record's mean sun-mesh forces (a planet's two mean forces are equal: its angular
        # momentum stays bounded)
        shares, lsf = load_sharing(history.force_sp[rec].mean(axis=0))
        meta = {"min_mesh_force_N": {f"sp{i}": float(history.force_sp[rec, i].min()) for i in range(n)}
                | {f"rp{i}": float(history.force_rp[rec, i].min()) for i in range(n)},
                "mean_mesh_force_N": {f"sp{i}": float(history.force_sp[rec, i].mean()) for i in range(n)}
                | {f"rp{i}": float(history.force_rp[rec, i].mean()) for i in range(n)},
                "load_sharing": [None if math.isnan(x) else x for x in shares], "load_sharing_factor": lsf,
                "waveform": items.law.waveform, "mesh_law_healthy": items.law.healthy}
        if reactions:
            meta["reaction_force_N"] = {
                name[len("F_reaction_"):]: {"min": float(values[rec].min()), "max": float(values[rec].max())}
                for name, values in reactions.items()}
        if bearings:
            meta["bearing_force_N"] = {
                name[len("F_bearing_"):]: {"min": float(values[rec].min()), "max": float(values[rec].max())}
                for name, values in bearings.items() if name.startswith("F_bearing_")}
            elastic = {name[len("F_bearing_"):-2] for name in bearings if name.startswith("F_bearing_")}
            meta["rigid_bearings"] = [m for m in self.member_names(items) if m not in elastic]
        return series, meta

    def law_is_healthy(self, items) -> bool:
        return bool(getattr(items.law, "healthy", True))

    # --------------------------------------------------------------------------- how faults apply to it
    def gear_teeth(self) -> dict[str, int]:
        """The gears a tooth fault can name, with their teeth: 'sun', 'planet0' .. 'planet<N−1>', 'ring'."""
        gb = self.gb
        return {"sun": gb.sun.teeth, **{f"planet{i}": gb.planet.teeth for i in range(gb.number_of_planets)},
                "ring": gb.ring.teeth}

    def gear_family(self, gear: str) -> str:
        """'sun', 'planet' or 'ring': the family of a gear name (which line family its tooth faults give)."""
        return "planet" if gear.startswith("planet") else gear

    def layout(self) -> "PlanetaryLayout":
        """The constants a fault of this stage needs (:class:`PlanetaryLayout`)."""
        from .mesh import mesh_phases
        gb, geo = self.gb, stage_geometry(self.gb)
        gamma_sp, gamma_rp = mesh_phases(gb.mesh.phasing, gb.sun.teeth, gb.ring.teeth, gb.planet_angles,
                                         gb.mesh.sun_ring_phase)
        return PlanetaryLayout(gb.sun.teeth, gb.planet.teeth, gb.ring.teeth, tuple(float(a) for a in gb.planet_angles),
                               geo.contact_ratio_sp, geo.contact_ratio_rp, tuple(gamma_sp), tuple(gamma_rp),
                               geo.k_min_sp, geo.k_min_rp, geo.pressure_angle_sp, geo.pressure_angle_rp)

    def tooth_placements(self, gear: str, tooth: int, contact_ratios: dict | None = None) -> list[tuple]:
        """Where tooth ``tooth`` of ``gear`` meets its mates: [(mesh key (planet, 'sp'|'rp'), period P, pair n,
        width ε, single-pair stiffness K_1 [N/m]), ...] (the counting of :mod:`mbs_models.faults`).
        ``contact_ratios``: {'sp': ε, 'rp': ε} instead of the stage's (the energy method's own)."""
        lay = self.layout()
        eps = {"sp": lay.contact_ratio_sp, "rp": lay.contact_ratio_rp, **(contact_ratios or {})}
        k1 = {"sp": lay.k_single_sp, "rp": lay.k_single_rp}
        return [(key, period, pair, eps[key[1]], k1[key[1]])
                for key, period, pair in planetary_tooth_placements(lay, self.gear_family(gear), gear, tooth)]

    def tooth_thickness(self, gear: str) -> float:
        """Approximate root thickness of a tooth of ``gear`` [m]: half its base pitch."""
        geo = stage_geometry(self.gb)
        return 0.5 * {"sun": geo.base_pitch_sun, "planet": geo.base_pitch_planet,
                      "ring": geo.base_pitch_ring}[self.gear_family(gear)]

    def crack_tables(self, crack, points: int | None = None) -> dict:
        """The energy method's loss tables of a crack given by its depth: {'sp'|'rp': (ε, [Δk_0..Δk_M])}
        (:func:`mbs_models.faults.energy_crack_tables`); refuses without the 'energy' waveform."""
        from .fault_kinds import CRACK_TABLE_POINTS, energy_crack_tables
        if self.gb.mesh.waveform != "energy":
            raise ParameterError("depth", f"{crack.depth} m", "a crack given by its depth needs the energy "
                                 f"waveform (gearbox.mesh.waveform = 'energy', not {self.gb.mesh.waveform!r}); with "
                                 "this waveform give stiffness_loss")
        found = energy_crack_tables(crack, self.gb, points or CRACK_TABLE_POINTS)
        return {mesh: value for (_, mesh), value in found.items()}

    def tooth_fault_lines(self, gear: str, speeds: dict[str, float]) -> list[LineSpec]:
        """The lines of a local fault on a tooth of ``gear`` (:mod:`mbs_models.faults` module text): its family's
        f, 2f, 3f and the mesh sidebands that survive the planets' phasing."""
        return self._family(self.gear_family(gear)[0] + "f", speeds)

    def all_fault_lines(self, speeds: dict[str, float]) -> list[LineSpec]:
        """Every tooth family's lines and the carrier family's (a healthy run listed against a faulty one)."""
        return [spec for family in ("sf", "pf", "rf", "c") for spec in self._family(family, speeds)]

    def carrier_fault_lines(self, speeds: dict[str, float]) -> list[LineSpec]:
        """What turns with the carrier (an unequal load sharing): f_c, 2f_c, 3f_c and f_m ± f_c, f_m ± 2f_c."""
        return self._family("c", speeds)

    def sun_fault_lines(self, speeds: dict[str, float]) -> list[LineSpec]:
        """What turns with the sun relative to the carrier (an eccentric sun), f_se = f_sg − f_c: its family."""
        return self._family("se", speeds)

    def _family(self, family: str, speeds: dict[str, float]) -> list[LineSpec]:
        from .lines import family_lines
        freqs = self.frequencies(speeds)
        gb = self.gb
        n, f_m = gb.number_of_planets, freqs.f_m
        f = {"sf": n * f_m / gb.sun.teeth, "pf": f_m / gb.planet.teeth, "rf": n * f_m / gb.ring.teeth,
             "c": freqs.f_c, "se": abs(freqs.f_sg - freqs.f_c)}[family]
        teeth = {"sf": gb.sun.teeth, "rf": gb.ring.teeth}.get(family, gb.planet.teeth)
        sidebands = [k for k in (1, 2) if family in ("c", "se")
                     or mesh_sideband_survives(family, 1, k, gb.mesh.phasing, n, teeth)]
        return family_lines(family, f, f_m, sidebands)

    # --------------------------------------------------------------------------- a failed step
    def stiffness_jump(self, mbs, items, threshold: float = 0.2) -> str:
        """'' or a description of a mesh stiffness that changes by more than ``threshold`` of its value within
        the failed step: along the stage's phase path from the last recorded (converged) carrier angle to
        Newton's last iterate, and a quarter of the step beyond it (the iterates oscillate across the jump, so
        the last one may stop just short of it), by the stage's own law (no mesh-law code of its own)."""
        import exudyn as exu
        try:
            t = float(mbs.systemData.GetTime())
            recorded = mbs.GetSensorStoredData(items.sensor_angles[1])
            t0 = float(recorded[-1, 0])
            before = items.absolute(t0, float(recorded[-1, -1]), 0.0, 1)[0]
            now_q = float(np.ravel(mbs.GetNodeOutput(items.node_carrier, exu.OutputVariableType.Coordinates))[-1])
            now = items.absolute(t, now_q, 0.0, 1)[0]
        except Exception:  # a failed run's state may not post-process: nothing to tell
            return ""
        law = items.law
        phi0, phi1 = law.mesh_phase(before), law.mesh_phase(now)
        # a double-contact spike (ε − 1 = 0.013 of a cycle on the paper's sun side) can be shorter than a step
        path = np.linspace(phi0, phi1 + 0.25 * (phi1 - phi0), 81)
        for kind, meshes in (("sun-planet", law.meshes_sp), ("ring-planet", law.meshes_rp)):
            for i, mesh in enumerate(meshes):
                k = mesh.stiffness_at(path - mesh.gamma)
                change = (k.max() - k.min()) / max(abs(k.max()), 1e-300)
                if change > threshold:
                    return (f"the {kind} mesh stiffness of planet {i} jumps between {k.min():.3g} and "
                            f"{k.max():.3g} N/m within the step")
        return ""


def load_sharing(mean_forces) -> tuple[list[float], float | None]:
    """Each planet's share of the load F̄_i / Σ F̄ and the load-sharing factor LSF = N max_i F̄_i / Σ_i F̄_i
    (1 = equal sharing) from the planets' mean mesh forces F̄_i [N]; LSF None when Σ F̄ is not > 0 (no load)."""
    forces = np.asarray(mean_forces, dtype=float)
    total = float(forces.sum())
    if not total > 1e-9 * max(1.0, float(np.abs(forces).max(initial=0.0))):
        return [float("nan")] * forces.size, None
    return [float(f / total) for f in forces], float(forces.size * forces.max() / total)


@dataclass(frozen=True)
class PlanetaryLayout:
    """A planetary stage's constants as its faults need them: teeth Z_s, Z_p, Z_r, planet angles ψ_i [rad],
    contact ratios ε, mesh phase offsets γ [cycles] (x = φ − γ), single-pair stiffnesses K_1 [N/m], operating
    pressure angles α [rad]."""

    teeth_sun: int
    teeth_planet: int
    teeth_ring: int
    planet_angles: tuple[float, ...]
    contact_ratio_sp: float
    contact_ratio_rp: float
    gamma_sp: tuple[float, ...]
    gamma_rp: tuple[float, ...]
    k_single_sp: float
    k_single_rp: float
    alpha_sp: float
    alpha_rp: float

    @property
    def number_of_planets(self) -> int:
        return len(self.planet_angles)


def planetary_tooth_placements(lay: PlanetaryLayout, family: str, gear: str, tooth: int) -> list[tuple]:
    """[(mesh key (planet, 'sp'|'rp'), period P, pair n)] of tooth ``tooth`` of ``gear`` (family 'sun', 'planet'
    or 'ring'), counted as :mod:`mbs_models.faults` says: a sun tooth reaches planet i Z_s (ψ_i − ψ_0)/2π cycles
    later (period Z_s), a ring tooth −Z_r (ψ_i − ψ_0)/2π (period Z_r), a planet tooth meets the ring half a
    planet turn after the sun (period Z_p); rounded to a whole pair of each mesh's own law."""
    psi, n, j = lay.planet_angles, lay.number_of_planets, tooth
    two_pi = 2.0 * math.pi
    out = []
    if family == "sun":
        for i in range(n):
            shift = lay.teeth_sun * (psi[i] - psi[0]) / two_pi + lay.gamma_sp[0] - lay.gamma_sp[i]
            out.append(((i, "sp"), lay.teeth_sun, (j + round(shift)) % lay.teeth_sun))
    elif family == "ring":
        for i in range(n):
            shift = -lay.teeth_ring * (psi[i] - psi[0]) / two_pi + lay.gamma_rp[0] - lay.gamma_rp[i]
            out.append(((i, "rp"), lay.teeth_ring, (j + round(shift)) % lay.teeth_ring))
    else:
        k = int(gear[len("planet"):])
        zp = lay.teeth_planet
        out.append(((k, "sp"), zp, j % zp))
        shift = 0.5 * zp + lay.gamma_sp[k] - lay.gamma_rp[k]
        out.append(((k, "rp"), zp, (j + round(shift)) % zp))
    return out


def mesh_sideband_survives(family: str, harmonic: int, sideband: int, phasing: str, number_of_planets: int,
                           teeth: int) -> bool:
    """Whether the line q f_m ± k f_fault (q = ``harmonic``, k = ``sideband``) of a sun ('sf') or ring ('rf')
    fault survives the sum over N equally spaced planets (Inalpolat and Kahraman, J. Sound Vib. 323 (2009)):
    always with in-phase meshes, and with sequentially phased ones when q Z ≡ 0 (mod N). A planet fault
    ('pf') is one planet's: always."""
    if family == "pf" or phasing == "in_phase" or number_of_planets == 1:
        return True
    return (harmonic * teeth) % number_of_planets == 0
