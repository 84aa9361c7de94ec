"""The parallel-axis stage as a stage type of a gearbox chain (docs/model.md section 10).

:class:`ParallelModel` answers the stage protocol of :mod:`mbs_models.gearbox` for a
:class:`~mbs_models.parallel.ParallelStageParameters` (its physics and builder are :mod:`mbs_models.parallel`).
"""
from __future__ import annotations

import math
from typing import Any

import numpy as np

from . import parallel as _par
from .lines import LineSpec, prefixed


class ParallelModel:
    """The stage protocol for a parallel stage (wraps :func:`mbs_models.parallel_builder.add_parallel_stage`)."""

    TYPE = "parallel"
    attaches = True  # torsional: the input gear can sit on the previous output node

    def __init__(self, stage: _par.ParallelStageParameters):
        self.stage = stage
        self.geo = _par.parallel_geometry(stage)

    @property
    def ratio(self) -> float:
        """ω_out/ω_in from the teeth, Z_in/Z_out."""
        return self.geo.ratio

    @property
    def kinematic_ratio(self) -> float:
        """ω_out/ω_in at zero deflection, rb_in/rb_out."""
        return self.geo.ratio_base_radii

    @property
    def mesh_settings(self):
        return self.stage.mesh

    def frequencies(self, speeds: dict[str, float]) -> None:
        """A pair has no eq. (25) set of characteristic frequencies (its lines are :meth:`lines`): None."""
        return None

    def scaled_mesh_stiffness(self, factor: float) -> _par.ParallelStageParameters:
        """The stage with its single-pair stiffness K_min [N/m] (and so every mesh stiffness) times ``factor``
        (the linearised excitation of :mod:`mbs_models.step_accuracy`)."""
        import dataclasses
        return dataclasses.replace(self.stage, mesh=dataclasses.replace(self.stage.mesh, k_min=self.geo.k_min * factor))

    def static_state(self, input_speed: float, input_torque: float) -> dict[str, Any]:
        """Speeds [rad/s], torques [N·m], the static mesh force T_in/rb_in [N] and deflection F/k̄ [m]."""
        s = _par.parallel_static_state(self.stage, input_torque)
        return {"type": "parallel", "input": self.stage.input, "output": self.stage.output,
                "input_speed_rad_s": input_speed, "output_speed_rad_s": input_speed * self.kinematic_ratio,
                "input_torque_Nm": input_torque, "output_torque_Nm": s["output_torque_Nm"],
                "mesh_force_N": s["force_N"], "deflection_m": s["deflection_m"]}

    def mesh_frequency(self, input_speed: float) -> float:
        """f_m = Z_in |ω_in| / 2π [Hz]."""
        return _par.parallel_mesh_frequency(self.stage, input_speed)

    def describe(self, state: dict[str, Any]) -> dict[str, Any]:
        geo = self.geo
        return {"teeth": [self.stage.pinion.teeth, self.stage.wheel.teeth],
                "transverse_contact_ratio": geo.transverse_contact_ratio,
                "overlap_ratio": geo.overlap_ratio, "contact_ratio": geo.contact_ratio,
                "mean_mesh_stiffness_N_per_m": geo.mean_stiffness,
                "pressure_angle_deg": math.degrees(geo.pressure_angle),
                "centre_distance_m": geo.centre_distance, "deflection_m": state["deflection_m"]}

    def check_time_step(self, step: float, input_speed: float, waveform: str | None = None,
                        steps_per_period: float | None = None) -> float:
        """h_max = 1 / (steps_per_period · H · f_m) [s], H the highest stiffness harmonic of the waveform (as
        :func:`mbs_models.kinematics.check_time_step` for a planetary stage); refuses a coarser ``step``."""
        from .kinematics import STEPS_PER_HARMONIC_PERIOD
        from .validation import ParameterError
        steps_per_period = steps_per_period or STEPS_PER_HARMONIC_PERIOD
        wf = waveform or self.stage.mesh.waveform
        h = {"smoothed": math.ceil(1.0 / self.stage.mesh.smoothing), "constant": 1}.get(wf, self.stage.mesh.harmonics)
        f_m = self.mesh_frequency(input_speed)
        f_top = h * f_m
        if f_top <= 0.0:
            return math.inf
        limit = 1.0 / (steps_per_period * f_top)
        if step > limit:
            raise ParameterError("time_step", step,
                                 f"too coarse: the mesh stiffness reaches {f_top:.1f} Hz (harmonic {h} of f_m = "
                                 f"{f_m:.1f} Hz); {steps_per_period:g} steps per period need a step <= {limit:.3e} s")
        return limit

    # --------------------------------------------------------------------------- the Exudyn build
    def add_to(self, mbs, ground: tuple[int, int], input_node: int | None, input_speed: float, input_torque: float,
               fidelity: str = "torsional", output_extra_inertia: float = 0.0, modifiers=None, **options):
        """Add the pair to ``mbs`` on the shared ``ground`` (:func:`mbs_models.parallel_builder.add_parallel_stage`), its
        input gear on ``input_node`` if given (torsional), started at ``input_speed`` [rad/s] with the static
        deflection of ``input_torque`` [N·m]; ``output_extra_inertia`` [kg·m²] on the output gear.
        ``modifiers``: the fault modifiers of the pair's one mesh ({'pair': [...]}, or a list)."""
        options.pop("minimal_coordinates", None)  # a planetary stage's option (mbs_models.planar_minimal)
        if isinstance(modifiers, dict):
            if set(modifiers) - {"pair"}:
                from .validation import ParameterError
                raise ParameterError("modifiers", sorted(map(str, modifiers)), "a parallel stage has one mesh: "
                                     "{'pair': [modifiers]} (or a list of modifiers)")
            modifiers = modifiers.get("pair", [])
        from .parallel_builder import add_parallel_stage
        return add_parallel_stage(mbs, self.stage, fidelity=fidelity, input_node=input_node, ground=ground,
                                       input_speed=input_speed, input_torque=input_torque,
                                       output_extra_inertia=output_extra_inertia, modifiers=tuple(modifiers or ()),
                                       **options)

    def ports(self, items) -> tuple[int, int, int, int]:
        return items.node_input, items.marker_input, items.node_output, items.marker_output

    def end_columns(self) -> tuple[int, int]:
        return 0, 1

    def rigidly_supported(self) -> bool:
        """Whether both bearings are rigid: the planar pair then carries no translation
        (:func:`mbs_models.planar.planar_model`)."""
        return self.stage.bearing_pinion.rigid and self.stage.bearing_wheel.rigid

    def planar_members(self) -> list[str]:
        """The gears of the planar model, each with x, y, θ."""
        return [self.stage.input, self.stage.output]

    def member_names(self, items) -> list[str]:
        return [self.stage.input, self.stage.output]

    def member_nodes(self, items) -> tuple[int, ...]:
        return items.node_input, items.node_output

    def reference_speed(self, items, end: str) -> float:
        ref = items.reference_speeds
        return ref[0 if end == "input" else 1] if ref else 0.0

    def shift(self, mbs, items, delta_in: float) -> None:
        """Turn the pair by a rigid motion: Δ [rad] on the input gear, Δ rb_in/rb_out on the output."""
        if delta_in == 0.0:
            return
        for node, factor in ((items.node_input, 1.0), (items.node_output, self.geo.ratio_base_radii)):
            q = list(mbs.GetNodeParameter(node, "initialCoordinates"))
            q[-1] += factor * delta_in
            mbs.SetNodeParameter(node, "initialCoordinates", q)

    def can_fuse_output_torque(self, items) -> bool:
        return False  # the generator's torque stays a load of its own

    def fuse_output_torque(self, mbs, items, torque, torque_description, flux_node) -> None:
        raise NotImplementedError("a parallel stage does not carry the generator's torque in its connector")

    def last_call(self, items):
        return None

    def kernel_backend(self, items) -> str:
        kernels = items.extra.get("kernels")  # the pair's generated force and Jacobian (mbs_models.kernels)
        return "none" if kernels is None else kernels.backend

    def add_record_sensors(self, mbs, items) -> dict:
        return {}

    # --------------------------------------------------------------------------- the record
    def mean_speeds(self, items, mbs, start: int = 0) -> dict[str, float]:
        """Mean speeds [rad/s] from the angles: {'input', 'output', and the gears' by name}."""
        t, q, _ = items.coordinates(mbs)
        w = (q[-1] - q[start]) / (t[-1] - t[start])
        return {"input": float(w[0]), "output": float(w[1]), self.stage.input: float(w[0]),
                self.stage.output: float(w[1])}

    def rigid_speeds(self, input_speed: float) -> dict[str, float]:
        out = input_speed * self.kinematic_ratio
        return {"input": input_speed, "output": out, self.stage.input: input_speed, self.stage.output: out}

    def lines(self, speeds: dict[str, float], prefix: str = "", group: str = "stage", first: bool = True,
              alone: bool = False) -> list[LineSpec]:
        """Shaft rotations f_in (first stage only), f_out, mesh f_m = Z_in f_in, 2f_m, 3f_m [Hz]."""
        out = [LineSpec(name, f, group, side) for name, f, group, side in
               _par.parallel_lines(self.stage, speeds["input"], speeds["output"], "", group)]
        return prefixed(out if first else out[1:], prefix)

    def record(self, mbs, items, first: int, bearing_sensors: dict | None = None) -> tuple[dict, dict]:
        """Series over the run [SI]: ``theta_<gear>``, ``omega_<gear>``, ``delta_pair`` (δ − e [m]) and
        ``F_pair`` [N]; metadata: the record's min and mean mesh force."""
        t, q, w = items.coordinates(mbs)
        history = _par.pair_history(items.law, q[:, 0], q[:, 1], w[:, 0], w[:, 1])
        series = {}
        for k, name in enumerate(self.member_names(items)):
            series[f"theta_{name}"], series[f"omega_{name}"] = q[:, k], w[:, k]
        series["delta_pair"], series["F_pair"] = history["deflection"], history["force"]
        rec = slice(first, None)
        meta = {"min_mesh_force_N": {"pair": float(np.min(history["force"][rec]))},
                "mean_mesh_force_N": {"pair": float(np.mean(history["force"][rec]))},
                "waveform": items.law.waveform, "mesh_law_healthy": not items.law.mesh.modifiers}
        return series, meta

    def law_is_healthy(self, items) -> bool:
        return not items.law.mesh.modifiers

    # --------------------------------------------------------------------------- how faults apply to it
    def gear_teeth(self) -> dict[str, int]:
        """The gears a tooth fault can name: 'pinion' and 'wheel', with their teeth."""
        return {"pinion": self.stage.pinion.teeth, "wheel": self.stage.wheel.teeth}

    def gear_family(self, gear: str) -> str:
        return gear

    def tooth_placements(self, gear: str, tooth: int, contact_ratios: dict | None = None) -> list[tuple]:
        """The pair's one phase x = Z_pinion θ_pinion/2π counts pair n = pinion tooth n mod Z_pinion = wheel
        tooth n mod Z_wheel, so tooth j of a gear is a pulse of period Z of that gear, offset j, width ε, on
        the pair's pair stiffness k_pair: [('pair', Z, j, ε, k_pair)]."""
        period = self.gear_teeth()[gear]
        return [("pair", period, tooth % period, self.geo.contact_ratio, self.geo.k_pair)]

    def tooth_thickness(self, gear: str) -> float:
        return 0.5 * self.geo.base_pitch

    def crack_tables(self, crack, points: int | None = None) -> dict:
        from .validation import ParameterError
        raise ParameterError("depth", f"{crack.depth} m", "a crack given by its depth needs the energy method, which "
                                                          "is the planetary stage's; on a parallel stage give "
                                                          "stiffness_loss")

    def tooth_fault_lines(self, gear: str, speeds: dict[str, float]) -> list[LineSpec]:
        """f_pinf = f_m/Z_pinion (the pinion's rotation) or f_whf = f_m/Z_wheel: f, 2f, 3f and f_m ± f, f_m ± 2f."""
        from .lines import family_lines
        f_m = self.mesh_frequency(speeds["input"])
        family = {"pinion": "pinf", "wheel": "whf"}[gear]
        return family_lines(family, f_m / self.gear_teeth()[gear], f_m, (1, 2))

    def all_fault_lines(self, speeds: dict[str, float]) -> list[LineSpec]:
        return self.tooth_fault_lines("pinion", speeds) + self.tooth_fault_lines("wheel", speeds)

    def stiffness_jump(self, mbs, items, threshold: float = 0.2) -> str:
        """As :meth:`mbs_models.stage_planetary.PlanetaryModel.stiffness_jump`, along the pair's phase."""
        import exudyn as exu
        law = items.law
        index = 0 if law.pinion_is_input else 1
        try:
            t = float(mbs.systemData.GetTime())
            recorded = mbs.GetSensorStoredData(items.sensor_angles[index])
            ref = items.reference_speeds[index] if items.reference_speeds else 0.0
            before = float(recorded[-1, -1]) + ref * float(recorded[-1, 0])
            node = items.node_input if index == 0 else items.node_output
            now = float(np.ravel(mbs.GetNodeOutput(node, exu.OutputVariableType.Coordinates))[-1]) + ref * t
        except Exception:
            return ""
        zp = law.teeth_pinion / (2.0 * math.pi)
        phi0, phi1 = zp * before, zp * now
        path = np.linspace(phi0, phi1 + 0.25 * (phi1 - phi0), 81)
        k = law.mesh.stiffness_at(path)
        if (k.max() - k.min()) / max(abs(k.max()), 1e-300) > threshold:
            return f"the pair's mesh stiffness jumps between {k.min():.3g} and {k.max():.3g} N/m within the step"
        return ""
