"""The planar stage's elastic bearings as generated kernel code (docs/model.md section 3.9): written into the
planar mesh kernel by :func:`mbs_models.kernels._emit_planar`, so a stage on kernels needs no spring-damper
connector of its own for them."""
from __future__ import annotations

import math

from .codegen import Writer, literal


def emit_planar_bearings(w: Writer, desc: dict, forces: bool, jacobian: bool) -> None:
    """The elastic bearings of ``desc["bearings"]`` ({member: [k [N/m], c [N·s/m]]} for 'sun', 'carrier',
    'ring' (a body) and 'planet', every pin) as generalized forces Q = −F ∂d/∂q, F = k d + c ḋ, and their
    f_ode2 k + f_ode2_t c times (∂d/∂q)ᵀ ∂d/∂q in J (:func:`mbs_models.planar.bearing_series` is the same law
    on a whole record). A central member's d is its (x, y); a planet's is its centre minus the carrier's
    pin point, d = (a cos ψ + x_p − x_c − a cos(θ_c + ψ), a sin ψ + y_p − y_c − a sin(θ_c + ψ)), whose
    gradients over (x_c, y_c, θ_c, x_p, y_p) are (−1, 0, a sin(θ_c + ψ), 1, 0) and (0, −1, −a cos(θ_c + ψ), 0,
    1). J is the whole derivative of these forces: with the geometric term F ∂²d/∂θ_c² and the damper's
    c ∂ḋ/∂θ_c (small against k a², but exact costs nothing here)."""
    bearings = desc.get("bearings") or {}
    if not bearings:
        return
    n = int(desc["planets"])
    ring_body = bool(desc.get("ring_body", desc.get("ring_turns")))
    central = [("sun", 0), ("carrier", 3)] + ([("ring", 3 * (2 + n))] if ring_body else [])
    for member, j in central:
        if member not in bearings:
            continue
        k, c = (literal(float(x)) for x in bearings[member])
        for m in (j, j + 1):
            if forces:
                w(f"Q{m} -= {k} * q{m} + {c} * v{m}")
            if jacobian:
                w(f"J[{m}, {m}] += f_ode2 * {k} + f_ode2_t * {c}")
    if "planet" not in bearings:
        return
    k, c = (float(x) for x in bearings["planet"])
    a = float(desc["centre_distance"])
    for i, psi in enumerate(float(p) for p in desc["psi"]):
        p = 6 + 3 * i
        w(f"cb = {literal(a)} * cos(q5 + {literal(psi)})")
        w(f"sb = {literal(a)} * sin(q5 + {literal(psi)})")
        w(f"fbx = {literal(k)} * ({literal(a * math.cos(psi))} + q{p} - q3 - cb) + {literal(c)} * (v{p} - v3 + v5 * sb)")
        w(f"fby = {literal(k)} * ({literal(a * math.sin(psi))} + q{p + 1} - q4 - sb) + {literal(c)} * (v{p + 1} - v4 - v5 * cb)")
        if forces:
            w(f"Q{p} -= fbx")
            w(f"Q{p + 1} -= fby")
            w("Q3 += fbx")
            w("Q4 += fby")
            w("Q5 -= fbx * sb - fby * cb")
        if jacobian:
            w(f"cbj = f_ode2 * {literal(k)} + f_ode2_t * {literal(c)}")
            w(f"cbx = f_ode2 * {literal(c)} * v5 * cb")  # c ∂ḋ/∂θ_c, x and y
            w(f"cby = f_ode2 * {literal(c)} * v5 * sb")
            gx, gy = {3: "-1.0", 5: "sb", p: "1.0"}, {4: "-1.0", 5: "-cb", p + 1: "1.0"}
            for g in (gx, gy):
                for ia, ga in g.items():
                    for ib, gb in g.items():
                        w(f"J[{ia}, {ib}] += cbj * {ga} * {gb}")
            for ia, ga in gx.items():
                w(f"J[{ia}, 5] += cbx * {ga}")
            for ia, ga in gy.items():
                w(f"J[{ia}, 5] += cby * {ga}")
            w("J[5, 5] += f_ode2 * (fbx * cb + fby * sb)")  # F ∂²d/∂θ_c²
