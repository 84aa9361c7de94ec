"""Law descriptions for generated kernels: what :mod:`mbs_models.kernels` can write, and the check of a
description (the plain data of ``StageMeshLaw.description()`` and ``ParallelMeshLaw.description()``) before
any code is generated from it (docs/model.md section 12)."""
from __future__ import annotations

from .validation import ParameterError

from .waveforms import DESCRIPTION_KINDS as WAVEFORM_KINDS  # noqa: E402  (the waveform names in one place)
MODIFIER_KINDS = ("stiffness_pulse", "te_offset", "te_pulse", "te_sine")
SHAPE_KINDS = ("box", "table")
SUN_TORQUE_KINDS = ("abc_machine",)


def _need(d: dict, key: str, path: str):
    if not isinstance(d, dict) or key not in d:
        raise ParameterError(f"{path}.{key}", None, "is missing from the law description")
    return d[key]


def _check_shape(shape: dict, path: str) -> None:
    kind = _need(shape, "kind", path)
    if kind not in SHAPE_KINDS:
        raise ParameterError(f"{path}.kind", kind, "must be one of " + ", ".join(map(repr, SHAPE_KINDS)))
    if kind == "box":
        _need(shape, "height", path)
        if float(shape.get("edge", 0.0)) < 0.0:
            raise ParameterError(f"{path}.edge", shape["edge"], "must be >= 0 cycles")
    elif len(_need(shape, "values", path)) < 2:
        raise ParameterError(f"{path}.values", shape["values"], "a pulse table needs at least 2 values (v_0..v_M)")


def check_description(desc: dict) -> dict:
    """Check a stage law description (the format of ``StageMeshLaw.description()``) and return it.

    {"fidelity": 'torsional' | 'planar', "planets": N, "ring_turns": bool, "rb": [rb_s, rb_p, rb_r] [m],
     "teeth": [Z_s, Z_p, Z_r], "psi": [ψ_i] [rad], "centre_distance": a [m], "alpha": [α_sp, α_rp] [rad],
     "reference_speeds": [Ω_s, Ω_c, Ω_p, Ω_r] [rad/s], "phase": {"teeth_ring": Z_r},
     "meshes": [{"planet": i, "kind": 'sp' | 'rp', "gamma": γ [cycles], "stiffness": {waveform},
                 "modifiers": [...], "damping": d [N·s/m], "contact_law": 'linear' | 'contact_loss'}] (2N),
     "te": {"form": 'paper' | 'kinematic', "amplitudes": [e_s, e_p, e_r] [m], "phases": [φ_s, φ_p, φ_r] [rad]},
     optional "sun_torque": {"kind": "abc_machine", "pole_pairs": P, "kt": k_t [N·m/Wb²], "theta_ref": [rad],
                             "omega_ref": Ω [rad/s], "clarke": [k_α, k_β]},
     optional (planar) "ring_body": bool, "bearings": {member: [k [N/m], c [N·s/m]]} (the elastic bearings the
     kernel carries: 'sun', 'carrier', 'ring', 'planet' for every pin; mbs_models.planar)}
    A waveform is {"kind": "constant", "value"}, {"kind": "rectangular", "low", "high", "double"},
    {"kind": "fourier", "mean", "amplitudes", "shift"}, {"kind": "smoothed", "k_min", "double", "width"} or
    {"kind": "table", "values"}; modifiers are {"kind": "stiffness_pulse" | "te_pulse", "period", "offset",
    "width", "shape"} and {"kind": "te_offset", "value"} (docs/model.md section 9).
    """
    if not isinstance(desc, dict):
        raise ParameterError("description", type(desc).__name__, "must be a dict (StageMeshLaw.description())")
    fidelity = _need(desc, "fidelity", "description")
    if fidelity not in ("torsional", "planar"):
        raise ParameterError("description.fidelity", fidelity, "must be 'torsional' or 'planar'")
    n = int(_need(desc, "planets", "description"))
    for member, law in (desc.get("bearings") or {}).items():
        if member not in ("sun", "carrier", "ring", "planet") or len(law) != 2 or not law[0] > 0.0 \
                or not law[1] >= 0.0:
            raise ParameterError(f"description.bearings.{member}", law, "a bearing of 'sun', 'carrier', 'ring' or "
                                 "'planet' is [k > 0 N/m, c >= 0 N*s/m]")
    meshes = _need(desc, "meshes", "description")
    if len(meshes) != 2 * n:
        raise ParameterError("description.meshes", len(meshes), f"needs 2N = {2 * n} meshes")
    for j, m in enumerate(meshes):
        path = f"description.meshes[{j}]"
        want = ("sp" if j < n else "rp", j % n)
        if (m.get("kind"), m.get("planet")) != want:
            raise ParameterError(path, (m.get("kind"), m.get("planet")),
                                 f"meshes are ordered sp of planets 0..N-1, then rp: expected {want}")
        w = _need(m, "stiffness", path)
        if w is None:
            raise ParameterError(f"{path}.stiffness", None, "a user's stiffness function has no kernel")
        kind = _need(w, "kind", f"{path}.stiffness")
        if kind not in WAVEFORM_KINDS:
            raise ParameterError(f"{path}.stiffness.kind", kind,
                                 "must be one of " + ", ".join(map(repr, WAVEFORM_KINDS)))
        if kind == "table" and len(w["values"]) < 2:
            raise ParameterError(f"{path}.stiffness.values", w["values"], "needs at least 2 values per cycle")
        if m.get("contact_law", "linear") not in ("linear", "contact_loss"):
            raise ParameterError(f"{path}.contact_law", m["contact_law"], "must be 'linear' or 'contact_loss'")
        for k, mod in enumerate(m.get("modifiers", ())):
            mpath = f"{path}.modifiers[{k}]"
            mk = _need(mod, "kind", mpath)
            if mk not in MODIFIER_KINDS:
                raise ParameterError(f"{mpath}.kind", mk, "must be one of " + ", ".join(map(repr, MODIFIER_KINDS)))
            if mk == "te_offset":
                _need(mod, "value", mpath)
                continue
            if mk == "te_sine":
                _need(mod, "amplitude", mpath)
                if float(_need(mod, "period", mpath)) <= 0.0:
                    raise ParameterError(f"{mpath}.period", mod["period"], "must be > 0 mesh cycles")
                continue
            if float(_need(mod, "period", mpath)) <= 0.0:
                raise ParameterError(f"{mpath}.period", mod["period"], "must be > 0 mesh cycles")
            if not 0.0 <= float(_need(mod, "width", mpath)) <= float(mod["period"]):
                raise ParameterError(f"{mpath}.width", mod["width"], "must be in [0, period] mesh cycles")
            _need(mod, "offset", mpath)
            _check_shape(_need(mod, "shape", mpath), f"{mpath}.shape")
    te = _need(desc, "te", "description")
    if te.get("form") not in ("paper", "kinematic"):
        raise ParameterError("description.te.form", te.get("form"), "must be 'paper' or 'kinematic'")
    torque = desc.get("sun_torque")
    if torque is not None and torque.get("kind") not in SUN_TORQUE_KINDS:
        raise ParameterError("description.sun_torque.kind", torque.get("kind"),
                             "must be one of " + ", ".join(map(repr, SUN_TORQUE_KINDS)))
    if fidelity == "planar" and any(float(x) != 0.0 for x in desc.get("reference_speeds", (0.0,) * 4)):
        raise ParameterError("description.reference_speeds", desc["reference_speeds"],
                             "the planar fidelity has no reference motion: all must be 0 rad/s")
    return desc



def supports(desc: dict | None) -> bool:
    """Whether this module can generate the kernels of ``desc`` (None, a user's law, or a waveform or modifier
    kind it does not know: the caller keeps the readable functions)."""
    if desc is None:
        return False
    for mesh in desc.get("meshes", ()):
        wave = mesh.get("stiffness")
        if not isinstance(wave, dict) or wave.get("kind") not in WAVEFORM_KINDS:
            return False
        if any(m.get("kind") not in MODIFIER_KINDS for m in mesh.get("modifiers", ())):
            return False
    torque = desc.get("sun_torque")
    return torque is None or torque.get("kind") in SUN_TORQUE_KINDS

