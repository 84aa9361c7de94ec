"""The planar stage in minimal coordinates as generated kernel code (docs/model.md section 3.9): a layout whose
carrier and planet pins are rigid, so the carrier and the planets carry their rotations alone (the planets
move with their pin points, ζ = η = 0), while the sun and/or the ring translate on elastic bearings.

Coordinates, in node order: the sun (x_s, y_s, θ_s) or θ_s, the carrier θ_c, the planets θ_i, and the ring
(x_r, y_r, θ_r), θ_r or nothing (``desc["layout"]``: {"sun": translates, "ring": translates, None without a
ring body}). With ζ = η = 0 and the carrier centred, the planar deflections of
:func:`mbs_models.kinematics.planar_mesh_deflections` are

    δ_sp = rb_s (θ_c − θ_s) − rb_p (θ_i − θ_c) + x_s sin(Ψ − α_s) − y_s cos(Ψ − α_s)
    δ_rp = rb_r (θ_c − θ_r) + rb_p (θ_i − θ_c) + x_r sin(Ψ + α_r) − y_r cos(Ψ + α_r),   Ψ = θ_c + ψ_i,

whose gradient over θ_c is the full model's total derivative along the pin motion (rb_s + rb_p + x_s cos(Ψ −
α_s) + y_s sin(Ψ − α_s) for the sun mesh). The planets' translational inertia N m_p a² is the carrier's (the
builder's), their centripetal force a pin reaction.
"""
from __future__ import annotations

import math

from .codegen import TWO_PI, Writer, literal
from .kernel_emit import _emit_force_law, _emit_planet_te, _emit_stiffnesses, _emit_te_base, _has_te_modifiers


def minimal_indices(desc: dict) -> dict[str, dict[str, int]]:
    """{member: {"x", "y", "th": coordinate index}} of the minimal layout (translating members have x, y)."""
    layout, n = desc["layout"], int(desc["planets"])
    out: dict[str, dict[str, int]] = {}
    i = 0

    def member(name: str, translates: bool) -> None:
        nonlocal i
        if translates:
            out[name] = {"x": i, "y": i + 1, "th": i + 2}
            i += 3
        else:
            out[name] = {"th": i}
            i += 1
    member("sun", bool(layout["sun"]))
    member("carrier", False)
    for k in range(n):
        member(f"planet{k}", False)
    if layout.get("ring") is not None:
        member("ring", bool(layout["ring"]))
    out["_size"] = {"size": i}
    return out


def minimal_size(desc: dict) -> int:
    return minimal_indices(desc)["_size"]["size"]


def emit_planar_minimal(w: Writer, desc: dict, forces: bool = True, jacobian: bool = False) -> list[str]:
    """The minimal layout's mesh forces Q0.. (``forces``) and/or f_ode2 Σ k g gᵀ + f_ode2_t Σ c g gᵀ into J
    (``jacobian``, J zeroed by the caller), with the elastic bearings of ``desc["bearings"]`` (the sun's and
    the ring's: F = k (x, y) + c (ẋ, ẏ)); returns the Q names."""
    idx = minimal_indices(desc)
    size = idx.pop("_size")["size"]
    n = int(desc["planets"])
    rbs, rbp, rbr = (float(r) for r in desc["rb"])
    alpha_sp, alpha_rp = (float(x) for x in desc["alpha"])
    ca_s, sa_s, ca_r, sa_r = math.cos(alpha_sp), math.sin(alpha_sp), math.cos(alpha_rp), math.sin(alpha_rp)
    zr = float(desc.get("phase", {}).get("teeth_ring", desc["teeth"][2])) / TWO_PI
    psi = [float(p) for p in desc["psi"]]
    meshes = desc["meshes"]
    sun, car, ring = idx["sun"], idx["carrier"]["th"], idx.get("ring")
    ths, wsn, thc, wc = f"q{sun['th']}", f"v{sun['th']}", f"q{car}", f"v{car}"
    thr, wr = (f"q{ring['th']}", f"v{ring['th']}") if ring else ("0.0", "0.0")
    w(f"phi = {literal(zr)} * ({thc} - {thr})")
    ks = _emit_stiffnesses(w, desc, "phi")
    if forces and any(_has_te_modifiers(mesh) for mesh in meshes):
        w(f"phid = {literal(zr)} * ({wc} - {wr})")
    te_list = _emit_te_base(w, desc, lambda i: (f"q{idx[f'planet{i}']['th']}", f"v{idx[f'planet{i}']['th']}"),
                            (ths, wsn), (thc, wc), (thr, wr)) if forces else None
    if forces:
        for j in range(size):
            w(f"Q{j} = 0.0")
    for i in range(n):
        thp = idx[f"planet{i}"]["th"]
        w(f"cp = cos({thc} + {literal(psi[i])})")
        w(f"sp = sin({thc} + {literal(psi[i])})")
        w(f"cs = cp * {literal(ca_s)} + sp * {literal(sa_s)}")
        w(f"ss = sp * {literal(ca_s)} - cp * {literal(sa_s)}")
        w(f"cr = cp * {literal(ca_r)} - sp * {literal(sa_r)}")
        w(f"sr = sp * {literal(ca_r)} + cp * {literal(sa_r)}")
        d_sp = f"{literal(rbs)} * ({thc} - {ths}) - {literal(rbp)} * (q{thp} - {thc})"
        d_rp = f"{literal(rbr)} * ({thc} - {thr}) + {literal(rbp)} * (q{thp} - {thc})"
        g_sp = {sun["th"]: literal(-rbs), car: literal(rbs + rbp), thp: literal(-rbp)}
        g_rp = {car: literal(rbr - rbp), thp: literal(rbp)}
        if ring:
            g_rp[ring["th"]] = literal(-rbr)
        if "x" in sun:
            d_sp += f" + q{sun['x']} * ss - q{sun['y']} * cs"
            g_sp.update({sun["x"]: "ss", sun["y"]: "(-cs)"})
            g_sp[car] = f"({literal(rbs + rbp)} + q{sun['x']} * cs + q{sun['y']} * ss)"
        if ring and "x" in ring:
            d_rp += f" + q{ring['x']} * sr - q{ring['y']} * cr"
            g_rp.update({ring["x"]: "sr", ring["y"]: "(-cr)"})
            g_rp[car] = f"({literal(rbr - rbp)} + q{ring['x']} * cr + q{ring['y']} * sr)"
        w(f"dsp = {d_sp}")
        w(f"drp = {d_rp}")
        for name, g in (("gs", g_sp), ("gr", g_rp)):
            for c, value in g.items():
                w(f"{name}_{c} = {value}")
        if jacobian:
            for mesh, g, name, k in ((meshes[i], g_sp, "gs", ks[i]), (meshes[n + i], g_rp, "gr", ks[n + i])):
                w(f"c{name} = f_ode2 * {k} + f_ode2_t * {literal(float(mesh.get('damping', 0.0)))}")
                for a in g:
                    w(f"c{name}a = c{name} * {name}_{a}")
                    for b in g:
                        w(f"J[{a}, {b}] += c{name}a * {name}_{b}")
        if not forces:
            continue
        w("vsp = " + " + ".join(f"gs_{c} * v{c}" for c in g_sp))
        w("vrp = " + " + ".join(f"gr_{c} * v{c}" for c in g_rp))
        _emit_planet_te(w, meshes, i, n, te_list)
        _emit_force_law(w, meshes[i], "fsp", ks[i], "dsp", "vsp")
        _emit_force_law(w, meshes[n + i], "frp", ks[n + i], "drp", "vrp")
        for c in sorted(set(g_sp) | set(g_rp)):
            terms = ([f"fsp * gs_{c}"] if c in g_sp else []) + ([f"frp * gr_{c}"] if c in g_rp else [])
            w(f"Q{c} -= " + " + ".join(terms))
    bearings = desc.get("bearings") or {}
    for member in ("sun", "ring"):
        where = idx.get(member)
        if member not in bearings or where is None or "x" not in where:
            continue
        k, c = (literal(float(x)) for x in bearings[member])
        for m in (where["x"], where["y"]):
            if forces:
                w(f"Q{m} -= {k} * q{m} + {c} * v{m}")
            if jacobian:
                w(f"J[{m}, {m}] += f_ode2 * {k} + f_ode2_t * {c}")
    return [f"Q{j}" for j in range(size)]
