"""``gearsig modes``: natural frequencies of the gearbox stage about rest, with the mean mesh stiffness."""
from __future__ import annotations

import argparse

from .common import add_fidelity_argument, add_source_arguments, load_source, print_json


def register(subparsers) -> None:
    parser = subparsers.add_parser(
        "modes", help="natural frequencies and mode types of the gearbox stage",
        description="Linearise the planetary stage about rest with the mean mesh stiffness (eps K_min) and "
                    "print its natural frequencies (rigid-body modes as 0 Hz) and mode types. The generator "
                    "rotor is lumped into the sun, or, where gearbox.output_shaft is given, is a rotor of its "
                    "own joined to the sun by the shaft (as in a run).")
    add_source_arguments(parser)
    add_fidelity_argument(parser)
    parser.add_argument("--stage-only", action="store_true",
                        help="the bare stage: no generator rotor and no shaft (the form published modal "
                             "tables use)")
    parser.add_argument("--json", action="store_true",
                        help="print JSON: natural_frequencies_hz, mode_types, coordinates, model, notes")
    parser.set_defaults(func=run)


def modal_model(params, stage_only: bool = False) -> tuple[dict, str]:
    """The keyword arguments of :func:`mbs_models.modes.stage_modes` for the drive train's stage, and a
    sentence saying what was modelled."""
    gen, shaft = params.generator, params.gearbox.output_shaft
    if stage_only:
        return {}, "bare stage (no generator rotor, no shaft)"
    if shaft is not None:
        return ({"shaft": shaft, "rotor_inertia": gen.rotor_inertia},
                f"generator rotor {gen.rotor_inertia:g} kg m^2 behind the output shaft "
                f"({shaft.torsional_stiffness:g} N m/rad, {shaft.inertia:g} kg m^2 '{shaft.inertia_model}')")
    return ({"sun_extra_inertia": gen.rotor_inertia},
            f"generator rotor {gen.rotor_inertia:g} kg m^2 lumped into the sun")


def planar_notes(params) -> list[str]:
    """What the user should know about a planar modal model of this stage."""
    from mbs_models.gearbox import as_chain, model_of
    from mbs_models.planar import planar_model
    stages = as_chain(params.gearbox).stages
    if params.fidelity == "planar" and planar_model([model_of(s) for s in stages])["model"] == "torsional":
        return ["all bearings are rigid (gearbox.supports gives no stiffness): the planar model reduces to the "
                "torsional one, and these are the torsional modes (a planar run of this stage carries the "
                "rotations alone); give bearing stiffnesses for translational and mixed modes"]
    return []


def run(args: argparse.Namespace) -> int:
    from mbs_models.modes import stage_modes
    params = load_source(args)
    if params.is_chain:
        return _run_chain(args, params)
    kwargs, model = modal_model(params, args.stage_only)
    modes = stage_modes(params.gearbox, fidelity=params.fidelity, **kwargs)
    notes = planar_notes(params)
    if args.json:
        out = modes.as_dict()
        out["source"] = params.name
        out["model"] = model
        out["notes"] = notes
        print_json(out)
        return 0
    print(f"{params.name}: {params.fidelity} stage, {len(modes.natural_frequencies_hz)} modes ({model})")
    for note in notes:
        print(f"note: {note}")
    print(f"{'#':>3}  {'frequency [Hz]':>15}  type")
    for i, (f, kind) in enumerate(zip(modes.natural_frequencies_hz, modes.mode_types), start=1):
        print(f"{i:>3}  {f:>15.2f}  {kind}")
    return 0


def _run_chain(args: argparse.Namespace, params) -> int:
    """A chain of stages: every stage and shaft, the generator rotor on the last output (or behind its shaft)."""
    import numpy as np

    from mbs_models.gearbox import chain_modes
    gen = params.generator
    # the generator rotor as a run has it: on the last output, or a body of its own behind the output shaft
    modes = chain_modes(params.gearbox, fidelity=params.fidelity,
                        generator_inertia=None if args.stage_only else gen.rotor_inertia)
    shaft = params.gearbox.output_shaft
    if args.stage_only:
        model = "bare stages (no generator rotor)"
    elif shaft is None:
        model = f"generator rotor {gen.rotor_inertia:g} kg m^2 lumped into the last stage's output"
    else:
        model = (f"generator rotor {gen.rotor_inertia:g} kg m^2 behind the output shaft "
                 f"({shaft.torsional_stiffness:g} N m/rad)")
    if args.json:
        out = modes.as_dict()
        out["source"] = params.name
        out["model"] = model
        print_json(out)
        return 0
    print(f"{params.name}: {params.fidelity} chain of {len(params.gearbox)} stages, "
          f"{len(modes.natural_frequencies_hz)} modes ({model})")
    print(f"{'#':>3}  {'frequency [Hz]':>15}  largest coordinate")
    for i, f in enumerate(modes.natural_frequencies_hz):
        shape = modes.mode_shapes[:, i]
        print(f"{i + 1:>3}  {f:>15.2f}  {modes.coordinate_names[int(np.argmax(np.abs(shape)))]}")
    return 0
