"""The README's convergence table: the full-load case at the defaults and the change of every listed line with
a smaller step, a doubled output rate and the reference profile (the runs of
tests/test_drivetrain.py::test_spectra_converged_in_step_and_sampling_rate), as Markdown rows.

    nice python benchmarks/convergence_table.py > table.md
"""
from __future__ import annotations

import os
import sys

sys.path.insert(0, os.path.dirname(os.path.dirname(os.path.abspath(__file__))))


def main() -> int:
    from coupling.presets import get_preset
    from coupling.protocol import RunProtocol
    from coupling.run import run_drivetrain
    params = get_preset("daneshi_far_2012")
    base = run_drivetrain(params, RunProtocol())
    # the steps as named (the step rule keeps the paper's stage at any of them, but the table says what it ran)
    variants = [("step 2e-5 s", RunProtocol(step=2e-5, step_rule="fixed")),
                ("step 1e-5 s", RunProtocol(step=1e-5, step_rule="fixed")),
                ("50 kHz output", RunProtocol(step=2e-5, sample_rate=50000.0, step_rule="fixed")),
                ("reference profile", RunProtocol(solver_profile="reference"))]
    others = []
    for label, protocol in variants:
        others.append(run_drivetrain(params, protocol))
        print(f"{label} done", file=sys.stderr, flush=True)
    print("| signal | line | found (Hz) | level (dB) | above floor (dB) | "
          + " | ".join(f"{label} (Δ dB)" for label, _ in variants) + " |")
    print("| --- | --- | --- | --- | --- | " + " | ".join("---" for _ in variants) + " |")
    for k, line in enumerate(base.lines):
        signal = "T_em" if line.signal == "torque" else "i_sa"
        deltas = " | ".join(f"{o.lines[k].level_db - line.level_db:+.2f}".replace("-", "−") for o in others)
        print(f"| {signal} | {line.name.replace('-', '−')} | {line.found_hz:.1f} | {line.level_db:.2f} | "
              f"{line.above_floor_db:.0f} | {deltas} |".replace("| -", "| −"))
    speeds = base.metadata["mean_speed_rpm"]
    print(f"\nMean speeds {speeds['sun']:.2f} rpm (sun) and {speeds['carrier']:.2f} rpm (carrier), mean T_em "
          f"{base.metadata['mean_torque_Nm']:.3f} N·m; solver {base.metadata['solver_statistics']}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
