"""The flux form's integrator settings on evidence: the largest line error against h = 1e-5 s of each flux form
and spectral radius ρ∞, at the loads 0, 0.25, 0.5, 0.75, 1, with a tooth fault, on the planar fidelity and on
the GRC chain (examples/grc_750kw.toml).

For every case the reference is a run at h = 1e-5 s (the separate flux equations, ρ∞ 0.6, as the earlier
study; planar: the kernel form, its ψ then as plain ODE2 velocities, with Newton's relative tolerance 1e-8,
because the separate form's numerical Jacobian cost 0.3 ms a step there); each candidate (form, ρ∞) runs at
the default step 4e-5 s or ``--candidate-step``. The kernel form's runs are marked "flux_integration":
"trapezoidal" (mbs_models.flux_trapezoid) or, the file's older ones, "velocity". The figure is the
largest |level difference| over the lines the reference holds 20 dB or more above their floor (at no load the
mesh harmonics of T_em sit at the numerical floor, -298 dB) [dB]. Runs go one after the other (the machine is shared).

    nice python benchmarks/flux_form_study.py --json study.json                 # every case (about an hour)
    python benchmarks/flux_form_study.py --cases load1 --radii 0.7 --json x.json  # one case
    python benchmarks/flux_form_study.py --cases load1 --radii 0.7 --no-separate --candidate-step 2e-5 \
        --references benchmarks/flux_form_study_results.json --json x.json       # a finer step, stored references
    python benchmarks/flux_form_study.py --table study.json                       # the README's rows
"""
from __future__ import annotations

import argparse
import dataclasses
import json
import os
import sys
import time

HERE = os.path.dirname(os.path.abspath(__file__))
ROOT = os.path.dirname(HERE)
sys.path.insert(0, ROOT)
sys.path.insert(0, HERE)

REFERENCE_STEP = 1e-5
CASES = {  # name: (what, load, fault, fidelity, settle [s], record [s])
    "load0": ("paper, no load", 0.0, False, "torsional", 1.0, 10.0),
    "load0.25": ("paper, 25 % load", 0.25, False, "torsional", 1.0, 10.0),
    "load0.5": ("paper, 50 % load", 0.5, False, "torsional", 1.0, 10.0),
    "load0.75": ("paper, 75 % load", 0.75, False, "torsional", 1.0, 10.0),
    "load1": ("paper, full load", 1.0, False, "torsional", 1.0, 10.0),
    "fault": ("paper, full load, cracked planet tooth", 1.0, True, "torsional", 1.0, 10.0),
    "planar": ("paper, full load, planar fidelity", 1.0, False, "planar", 0.5, 2.0),
    "grc": ("GRC 750 kW chain, full load", 1.0, False, "torsional", 0.5, 2.0),
    # the same at 2e-5 s (--candidate-step 2e-5 with grc's reference; earlier runs, before the table kept the
    # step of each run apart): the chain's step rule allows 4e-5 s
    "grc_2e-5": ("GRC 750 kW chain, full load, step 2e-5 s", 1.0, False, "torsional", 0.5, 2.0),
}


def _params(case: str):
    if case == "grc":
        from coupling.config import load_config
        return load_config(os.path.join(ROOT, "examples", "grc_750kw.toml"))
    from coupling.presets import get_preset
    return get_preset("daneshi_far_2012")


def run(case: str, step: float, form: str, radius: float, relative_tolerance: float | None = None) -> dict:
    import coupling.run as run_module
    from coupling import solver_settings
    from coupling.protocol import RunProtocol
    from integrator_study import tooth_fault
    what, load, fault, fidelity, settle, record = CASES[case]
    params = _params(case)
    import mbs_models.gearbox as rule_module  # the step rule, which coupling.preflight imports at each run
    rule = "check_chain_time_step"
    saved = getattr(rule_module, rule), solver_settings.KERNEL_RELATIVE_TOLERANCE
    setattr(rule_module, rule, lambda *a, **k: None)  # the study measures the rule's candidates
    if relative_tolerance is not None:
        solver_settings.KERNEL_RELATIVE_TOLERANCE = relative_tolerance
    try:
        protocol = RunProtocol(load=load, settle_time=settle, record_time=record, resolution=1.0 / record, step=step,
                               spectral_radius=radius, flux_equations=form,
                               step_rule="fixed")  # the study measures the step it names
        start = time.perf_counter()
        result = run_module.run_drivetrain(params, protocol, fidelity=fidelity,
                                           mesh_modifiers=tooth_fault(params) if fault else None)
        wall = time.perf_counter() - start
    finally:
        setattr(rule_module, rule, saved[0])
        solver_settings.KERNEL_RELATIVE_TOLERANCE = saved[1]
    st = result.metadata["solver_statistics"]
    # the kernel form's fluxes go by the trapezoidal rule (mbs_models.flux_trapezoid); the file's older kernel
    # runs, "velocity", integrated them as plain ODE2 velocities, damped by ρ∞ too
    integration = {"flux_integration": "trapezoidal"} if form == "kernel" else {}
    return {"case": case, "step": step, "form": form, **integration, "spectral_radius": radius,
            "relative_tolerance": relative_tolerance,
            "wall_s": wall, "us_per_step": 1e6 * st["solve_wall_s"] / st["steps"],
            "newton_per_step": st["newton_iterations"] / st["steps"],
            "lines": {f"{l.signal} {l.name}": l.level_db for l in result.lines if l.resolved},
            "above_floor": {f"{l.signal} {l.name}": l.above_floor_db for l in result.lines if l.resolved}}


# lines nearer their local floor than this are numerical noise, not levels to compare: at no load the mesh
# harmonics of T_em sit near -298 dB re 26 N m, 5-7 dB above a floor of rounding (coupling.spectra's 6 dB
# detection lets them through); every line of the loaded cases stands 30 dB or more above its floor
DETECTED_DB = 20.0


def worst(candidate: dict, reference: dict, above_floor: dict | None = None) -> tuple[float, str]:
    """Largest |level difference| [dB] over the lines the reference has at least DETECTED_DB above its floor."""
    diffs = {k: v - reference[k] for k, v in candidate.items()
             if k in reference and (above_floor is None or above_floor.get(k, DETECTED_DB) >= DETECTED_DB)}
    name = max(diffs, key=lambda k: abs(diffs[k]))
    return abs(diffs[name]), name


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--cases", default=",".join(CASES))
    parser.add_argument("--radii", default="0.5,0.7,0.9", help="ρ∞ of the kernel form's candidates")
    parser.add_argument("--separate-radius", type=float, default=0.3, help="ρ∞ of the separate form's candidate")
    parser.add_argument("--json", help="write (and append to) this file")
    parser.add_argument("--references", nargs="+", default=[], help="study files whose h = 1e-5 s runs to reuse")
    parser.add_argument("--no-separate", action="store_true", help="only the kernel form's candidates")
    parser.add_argument("--candidate-step", type=float, default=4e-5, help="step of the candidates [s]")
    parser.add_argument("--tolerances", default="", help="Newton relative tolerances of the kernel form's candidates "
                                                        "(default: coupling.solver_settings' own)")
    parser.add_argument("--table", nargs="+", help="print the README rows of study files and stop")
    args = parser.parse_args()
    if args.table:
        return print_table([r for path in args.table for r in json.load(open(path))])
    out = json.load(open(args.json)) if args.json and os.path.exists(args.json) else []
    stored = {r["case"]: r for path in args.references for r in json.load(open(path)) if r.get("reference")}
    for case in [c.strip() for c in args.cases.split(",") if c.strip()]:
        planar = CASES[case][3] == "planar"
        chain = case == "grc"
        if case in stored:
            ref = stored[case]
        elif planar:  # the separate form's numerical Jacobian costs 0.3 ms a step: the kernel form, tight Newton
            ref = run(case, REFERENCE_STEP, "kernel", 0.6, relative_tolerance=1e-8)
        else:
            ref = run(case, REFERENCE_STEP, "separate", 0.6)
        print(f"{case}: reference h = 1e-5 s ({ref['form']}), {ref['wall_s']:.0f} s", flush=True)
        rows = [] if args.no_separate else [("separate", args.separate_radius)]
        tolerances = [float(x) for x in args.tolerances.split(",") if x.strip()] or [None]
        rows += [("kernel", float(r), tol) for r in args.radii.split(",") if r.strip() for tol in tolerances]
        if args.json and case not in stored:
            out.append(dict(ref, reference=True))
            with open(args.json, "w") as f:
                json.dump(out, f, indent=1)
        for form, radius, *tol in rows:
            from coupling.run import RunDiverged
            try:
                r = run(case, args.candidate_step, form, radius, tol[0] if tol else None)
            except RunDiverged as error:  # recorded, not fatal: the study goes on
                print(f"  {form:8s} rho {radius:.2f}: diverged ({error})", flush=True)
                out.append({"case": case, "step": args.candidate_step, "form": form, "spectral_radius": radius,
                            **({"flux_integration": "trapezoidal"} if form == "kernel" else {}),
                            "diverged": str(error),
                            "relative_tolerance": tol[0] if tol else None, "lines": {}, "worst_db": float("inf"),
                            "worst_line": "diverged"})
                continue
            r["worst_db"], r["worst_line"] = worst(r["lines"], ref["lines"], ref.get("above_floor"))
            print(f"  {form:8s} rho {radius:.2f} tol {r['relative_tolerance']}: largest line error {r['worst_db']:.3f} dB ({r['worst_line']}), "
                  f"{r['us_per_step']:.1f} us/step, Newton {r['newton_per_step']:.2f}/step", flush=True)
            out.append(r)
            if args.json:
                with open(args.json, "w") as f:
                    json.dump(out, f, indent=1)
        if args.json:
            with open(args.json, "w") as f:
                json.dump(out, f, indent=1)
    return 0


def print_table(rows: list[dict]) -> int:
    refs = {r["case"]: r for r in rows if r.get("reference")}
    if "grc" in refs:
        refs.setdefault("grc_2e-5", refs["grc"])
    for r in rows:  # the figure again, with the detection rule of this version
        if not r.get("reference") and not r.get("diverged") and r["case"] in refs:
            r["worst_db"], r["worst_line"] = worst(r["lines"], refs[r["case"]]["lines"], refs[r["case"]].get("above_floor"))
    from coupling.solver_settings import KERNEL_RELATIVE_TOLERANCE

    def key(r):  # a column: step (the case grc_2e-5 is its own row), form, ρ∞, Newton tolerance
        tol = r.get("relative_tolerance") or (KERNEL_RELATIVE_TOLERANCE if r["form"] == "kernel" else 0.0)
        step = r.get("step") or 4e-5
        step = 4e-5 if r["case"] == "grc_2e-5" else step
        form = r["form"] + (" (ψ as velocities)" if r.get("flux_integration") == "velocity" else "")
        return -step, form, r["spectral_radius"], tol if tol != KERNEL_RELATIVE_TOLERANCE else 0.0
    forms = sorted({key(r) for r in rows if not r.get("reference")})
    print("| case | " + " | ".join(f"{f} ρ∞ {rho:g}" + (f", tol {tol:g}" if tol else "") + ("" if -h == 4e-5 else f", {-h:g} s")
                                   for h, f, rho, tol in forms) + " |")
    print("| --- | " + " | ".join("---" for _ in forms) + " |")
    for case, (what, *_rest) in CASES.items():
        got = {key(r): r for r in rows if r["case"] == case and not r.get("reference")}
        if not got:
            continue
        cells = [("diverged" if got[k].get("diverged") else f"{got[k]['worst_db']:.2f} dB ({got[k]['worst_line']})")
                 if k in got else "–" for k in forms]
        print(f"| {what} | " + " | ".join(cells) + " |")
    return 0


if __name__ == "__main__":
    sys.exit(main())
