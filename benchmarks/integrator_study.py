"""Integrator settings on evidence: GeneralizedAlpha's spectral radius ρ∞ and step against h = 1e-5 s.

For every load, the paper's case (1 s settle + 10 s record by default) is run at h = 1e-5 s, sampled at each
candidate's output rate, and at each candidate (step, ρ∞); the figure is the largest |level difference| over
the line table [dB]. A candidate whose step is coarser than ``check_time_step``'s rule is run anyway (the rule
is what this study informs). Runs go one after the other (the machine is shared).

    nice python benchmarks/integrator_study.py --loads 0.25,0.5,1 --json study.json
    python benchmarks/integrator_study.py --fault        # a cracked planet tooth on planet 0 as well
"""
from __future__ import annotations

import argparse
import json
import os
import sys
import time

HERE = os.path.dirname(os.path.abspath(__file__))
sys.path.insert(0, os.path.dirname(HERE))

# (step [s], output rate [Hz], spectral radius)
CANDIDATES = [(4e-5, 25000.0, 0.6), (4e-5, 25000.0, 0.3), (4e-5, 25000.0, 0.0), (5e-5, 20000.0, 0.0),
              (5e-5, 20000.0, 0.3)]
REFERENCE_STEP = 1e-5


def tooth_fault(params):
    """A cracked tooth on planet 0: its stiffness 30 % lower while that tooth is in mesh, in both meshes
    (it meets each mesh every Z_p mesh cycles, for ε cycles)."""
    from mbs_models.kinematics import resolve_mesh_law
    from mbs_models.mesh_law import PulseShape, StiffnessPulse
    gb = params.gearbox
    law = resolve_mesh_law(gb, params.generator.rotor_inertia)
    zp = float(gb.planet.teeth)
    return {(0, "sp"): [StiffnessPulse(zp, 0.0, law.contact_ratio_sp,
                                       PulseShape(height=0.3 * law.k_min_sp, edge=0.05))],
            (0, "rp"): [StiffnessPulse(zp, 0.0, law.contact_ratio_rp,
                                       PulseShape(height=0.3 * law.k_min_rp, edge=0.05))]}


def run(params, load, step, rate, radius, settle, record, modifiers=None) -> dict:
    import coupling.run as run_module
    from coupling.protocol import RunProtocol
    import mbs_models.gearbox as rule_module  # the step rule, which coupling.preflight imports at each run
    saved = rule_module.check_chain_time_step
    rule_module.check_chain_time_step = lambda *a, **k: None  # the study measures the rule's candidates
    try:  # the separate flux equations at every step ('auto' takes the kernel form at 2e-5 s and finer)
        protocol = RunProtocol(load=load, settle_time=settle, record_time=record, resolution=1.0 / record,
                               step=step, sample_rate=rate, spectral_radius=radius, flux_equations="separate",
                               step_rule="fixed")  # the study measures the step it names
        start = time.perf_counter()
        result = run_module.run_drivetrain(params, protocol, mesh_modifiers=modifiers)
        wall = time.perf_counter() - start
    finally:
        rule_module.check_chain_time_step = saved
    st = result.metadata["solver_statistics"]
    return {"load": load, "step": step, "rate": rate, "spectral_radius": radius, "wall_s": wall,
            "us_per_step": 1e6 * st["solve_wall_s"] / st["steps"], "newton_per_step": st["newton_iterations"] / st["steps"],
            "lines": {f"{l.signal} {l.name}": l.level_db for l in result.lines}}


def main() -> int:
    from coupling.presets import get_preset
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--loads", default="0.25,0.5,1")
    parser.add_argument("--settle", type=float, default=1.0)
    parser.add_argument("--record", type=float, default=10.0)
    parser.add_argument("--fault", action="store_true", help="also the full load with a cracked planet tooth")
    parser.add_argument("--json", help="write every figure to this file")
    args = parser.parse_args()
    params = get_preset("daneshi_far_2012")
    cases = [(float(x), None, "healthy") for x in args.loads.split(",")]
    if args.fault:
        cases.append((1.0, tooth_fault(params), "tooth fault"))
    out = []
    for load, modifiers, label in cases:
        refs = {}
        for rate in sorted({c[1] for c in CANDIDATES}):
            refs[rate] = run(params, load, REFERENCE_STEP, rate, 0.6, args.settle, args.record, modifiers)
            print(f"{label} load {load:g}: h = 1e-5 s at {rate:g} Hz, {refs[rate]['wall_s']:.0f} s", flush=True)
        for step, rate, radius in CANDIDATES:
            r = run(params, load, step, rate, radius, args.settle, args.record, modifiers)
            ref = refs[rate]["lines"]
            diffs = {k: v - ref[k] for k, v in r["lines"].items() if k in ref}
            worst = max(diffs, key=lambda k: abs(diffs[k]))
            r.update(case=label, worst_db=abs(diffs[worst]), worst_line=worst, diffs=diffs)
            out.append(r)
            print(f"  h = {step:g} s, rho = {radius:g}: largest line error {abs(diffs[worst]):.3f} dB ({worst}), "
                  f"{r['us_per_step']:.1f} us/step, Newton {r['newton_per_step']:.2f}/step", flush=True)
        out.append({"case": label, "load": load, "reference": refs})
    if args.json:
        with open(args.json, "w") as f:
            json.dump(out, f, indent=1)
    return 0


if __name__ == "__main__":
    sys.exit(main())
