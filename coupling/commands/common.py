"""Options and helpers that several sub-commands share."""
from __future__ import annotations

import argparse
import dataclasses
import json
import sys

from ..parameters import DrivetrainParameters


def add_source_arguments(parser: argparse.ArgumentParser) -> None:
    """``--preset NAME`` or ``--config FILE`` (default: the paper's preset)."""
    group = parser.add_mutually_exclusive_group()
    group.add_argument("--preset", metavar="NAME", help="a named parameter set (default: daneshi_far_2012)")
    group.add_argument("--config", metavar="FILE", help="a TOML configuration file (see examples/)")
    parser.add_argument("--plugin", metavar="FILE", action="append", default=None,
                        help="a Python file that registers an element kind of your own, e.g. a fault kind "
                             "(examples/planet_runout.py); repeatable. It is code: load only files you trust")


def load_source(args: argparse.Namespace) -> DrivetrainParameters:
    """The parameters that ``--preset`` or ``--config`` names."""
    from ..config import load_config
    from ..plugins import load_plugins
    from ..presets import get_preset
    plugins = load_plugins(getattr(args, "plugin", None) or [], key="--plugin")
    if getattr(args, "config", None):
        params = load_config(args.config)
    else:
        params = get_preset(args.preset or "daneshi_far_2012")
    if getattr(args, "fidelity", None) is not None and args.fidelity != params.fidelity:
        params = dataclasses.replace(params, fidelity=args.fidelity)
    if plugins:  # recorded with the parameters, so that results and a sweep's workers know them
        params = dataclasses.replace(params, plugins=tuple(dict.fromkeys(params.plugins + plugins)))
    return params


def add_fidelity_argument(parser) -> None:
    """``--fidelity torsional|planar``: overrides the parameters' ``fidelity`` (read by :func:`load_source`)."""
    from mbs_models.kinematics import FIDELITIES
    parser.add_argument("--fidelity", choices=FIDELITIES, default=None,
                        help="stage model: torsional (rotations only, rigid bearings) or planar (rotations and "
                             "in-plane translations, the gearbox.supports bearings); default: the file's "
                             "'fidelity' key, else torsional")


def print_json(obj) -> None:
    json.dump(obj, sys.stdout, indent=2, allow_nan=False)
    sys.stdout.write("\n")


def add_protocol_arguments(parser) -> None:
    """The run-protocol options shared by ``gearsig run`` and ``gearsig sweep`` (read by
    :func:`protocol_from_args`)."""
    from ..protocol import KERNEL_CHOICES, SOLVER_PROFILES, RunProtocol
    defaults = RunProtocol()
    parser.add_argument("--load", type=float, default=defaults.load,
                        help="carrier drive as a fraction of the rated 26 N·m at the generator (default 1)")
    parser.add_argument("--settle", type=float, default=defaults.settle_time, help="settling time [s] (default 1)")
    parser.add_argument("--record", type=float, default=defaults.record_time, help="record time [s] (default 10)")
    parser.add_argument("--stiffness", choices=("varying", "constant"), default="varying",
                        help="mesh stiffness: the gearbox's waveform, or constant ε K_min (the paper's Fig. 7c)")
    parser.add_argument("--step", type=float, default=defaults.step,
                        help=f"solver step [s] (default {defaults.step:g}); with --step-rule accuracy the largest one")
    parser.add_argument("--step-rule", choices=("accuracy", "fixed"), default=defaults.step_rule,
                        help="'accuracy' (default): divide --step by the smallest whole number (up to 8) whose "
                             "predicted line error, from the linearised gear train, is within 0.1 dB (a mode near "
                             "a line needs a finer step: the GRC gearbox takes half of 4e-5 s); 'fixed': --step as given")
    parser.add_argument("--sample-rate", type=float, default=defaults.sample_rate,
                        help=f"output sampling rate [Hz] (default {defaults.sample_rate:g})")
    parser.add_argument("--resolution", type=float, default=None,
                        help="frequency resolution asked for [Hz], > 0 (default 1/record)")
    parser.add_argument("--solver", choices=("generalized_alpha", "rk44"), default=defaults.solver,
                        help="time integrator: 'generalized_alpha' (implicit, numerically damped; default) or "
                             "'rk44' (explicit Runge-Kutta; needs a much smaller --step for the stiff meshes)")
    parser.add_argument("--solver-profile", choices=SOLVER_PROFILES, default=defaults.solver_profile,
                        help="'fast' (default): fused user functions, analytic mesh Jacobian, the flux equations "
                             "in the compiled kernel (--flux-equations); 'reference': one Python user function per model part "
                             "(the readable path); their line tables agree within 0.02 dB (0.011 dB measured on the full-load case, 1 s + 10 s; README)")
    parser.add_argument("--kernels", choices=KERNEL_CHOICES, default=defaults.kernels,
                        help="how the fast profile evaluates the mesh law: 'auto' (default: generated kernels "
                             "compiled by numba when installed, else run as plain Python), 'numba', 'c' (the "
                             "step's user functions compiled by the system C compiler, about 0.3 s a law, the "
                             "rest plain Python: short runs), 'python', or 'none' (the readable Python functions)")
    parser.add_argument("--flux-equations", choices=("auto", "kernel", "separate"), default=defaults.flux_equations,
                        help="'kernel': the generator's fluxes inside the compiled mesh kernel (one Newton "
                             "iteration a step, ψ by the trapezoidal rule, about two thirds of the time; its "
                             "line table within 0.012 dB of 'separate', README); 'separate': the flux equations "
                             "as their own block; 'auto' (default): 'kernel' where it can be built, else "
                             "'separate'")
    parser.add_argument("--current-order", type=int, default=defaults.current_order,
                        help="highest order |n|+|p|+|q| of the eq. (36) stator-current sidebands "
                             f"fs ± n f_sg ± p f_p ± q f_m in the line table (default {defaults.current_order})")

    add_fidelity_argument(parser)
    parser.add_argument("--fault", metavar="KIND:KEY=VALUE,...", action="append", default=[],
                        help="add a gear fault (repeat for several), e.g. tooth_crack:gear=sun,tooth=0,"
                             "stiffness_loss=0.3 or planet_position_error:planet=1,tangential_error=20um; kinds: "
                             "tooth_crack, pitting, planet_position_error, sun_eccentricity, carrier_eccentricity")
    parser.add_argument("--fault-lines", choices=("auto", "all"), default="auto",
                        help="'auto' (default): list the fault lines of the run's faults; 'all': list every "
                             "family's (sun, planet, ring, carrier), also in a healthy run, for comparison")


def check_record(record: float, resolution: float | None) -> None:
    """Refuse ``--record`` <= 0 and a given ``--resolution`` <= 0, by their option names."""
    import math

    from mbs_models.validation import ParameterError, quantity
    if not (math.isfinite(record) and record > 0.0):
        raise ParameterError("--record", quantity(record, "s"), "the record time must be > 0 s (its inverse is the "
                                                                "frequency resolution)")
    if resolution is not None and not (math.isfinite(resolution) and resolution > 0.0):
        raise ParameterError("--resolution", quantity(resolution, "Hz"), "must be > 0 Hz (leave it out for "
                                                                         "1/record)")


def protocol_from_args(args):
    """The :class:`~coupling.protocol.RunProtocol` that the options of :func:`add_protocol_arguments` give.

    ``--record`` and ``--resolution`` are checked here, with their option names (a zero record would
    otherwise divide by zero in the default resolution 1/record; a zero resolution is refused, not read
    as "not given")."""
    from ..protocol import RunProtocol
    check_record(args.record, args.resolution)
    return RunProtocol(load=args.load, settle_time=args.settle, record_time=args.record, step=args.step,
                       sample_rate=args.sample_rate, stiffness=args.stiffness, solver=args.solver,
                       resolution=args.resolution if args.resolution is not None else 1.0 / args.record,
                       current_order=args.current_order, solver_profile=args.solver_profile,
                       kernels=args.kernels, flux_equations=getattr(args, "flux_equations", "auto"),
                       fault_lines=getattr(args, "fault_lines", "auto"),
                       step_rule=getattr(args, "step_rule", "accuracy"))


def parse_fault(text: str):
    """A fault from ``KIND:KEY=VALUE,...`` (``tooth_crack:gear=sun,tooth=0,stiffness_loss=0.3``); a value may
    carry a unit of its key's dimension (``tangential_error=20um``). The keys are those of the fault's
    ``[[faults]]`` table."""
    from mbs_models.faults import FAULT_KINDS
    from mbs_models.validation import ParameterError
    from ..config import ConfigError, build_fault
    kind, sep, rest = text.partition(":")
    kind = kind.strip()
    if kind not in FAULT_KINDS:
        raise ParameterError("--fault", text, "expected KIND:KEY=VALUE,... with KIND one of " + ", ".join(FAULT_KINDS))
    table: dict = {"kind": kind}
    for item in filter(None, (piece.strip() for piece in rest.split(","))):
        key, eq, value = item.partition("=")
        if not eq or not key.strip():
            raise ParameterError("--fault", text, f"{item!r} is not KEY=VALUE")
        if key.strip() in table:
            raise ParameterError(f"--fault {kind}.{key.strip()}", text, "the key is given twice: give each key once")
        table[key.strip()] = _plain_value(value.strip())
    try:
        return build_fault(table, "--fault")
    except ConfigError as error:
        raise ParameterError(error.path, error.value, f"{error.rule} (in --fault {text})") from None


def _plain_value(text: str):
    """An integer, a number, or the text itself (a name, or a number with a unit)."""
    for convert in (int, float):
        try:
            return convert(text)
        except ValueError:
            pass
    return text


def apply_fault_arguments(params: DrivetrainParameters, args) -> DrivetrainParameters:
    """``params`` with the faults of ``--fault`` added after those of the configuration."""
    import dataclasses
    texts = getattr(args, "fault", None) or []
    if not texts:
        return params
    return dataclasses.replace(params, faults=tuple(params.faults) + tuple(parse_fault(t) for t in texts))


def add_wind_arguments(parser) -> None:
    """The wind options of a rotor drive (``[drive] type = "wind_rotor"``, e.g. ``--preset wind_4kw``), read
    by :func:`apply_wind_options`."""
    parser.add_argument("--wind", type=float, default=None, metavar="M/S",
                        help="mean (or constant) wind speed at hub height [m/s] (default: the drive's, for "
                             "wind_4kw its rated 9.994 m/s)")
    parser.add_argument("--wind-file", default=None, metavar="F.csv",
                        help="wind speed from a CSV file of (time s, speed m/s) rows covering the run")
    parser.add_argument("--turbulence", type=float, default=None, metavar="TI",
                        help="turbulent wind: IEC 61400-1 Kaimal turbulence of this intensity σ/V (e.g. 0.12)")
    parser.add_argument("--seed", type=int, default=None,
                        help="seed of the turbulence (reproducible; a sweep needs one)")


def apply_wind_options(params: DrivetrainParameters, args) -> DrivetrainParameters:
    """``params`` with the wind that ``--wind``, ``--wind-file``, ``--turbulence`` and ``--seed`` ask for."""
    import dataclasses

    from mbs_models.validation import ParameterError
    options = {"--wind": getattr(args, "wind", None), "--wind-file": getattr(args, "wind_file", None),
               "--turbulence": getattr(args, "turbulence", None), "--seed": getattr(args, "seed", None)}
    given = [name for name, value in options.items() if value is not None]
    if not given:
        return params
    drive = params.drive
    if drive is None or drive.type != "wind_rotor":
        raise ParameterError(given[0], options[given[0]], "needs a wind-rotor drive ([drive] type = 'wind_rotor' "
                                                          "in the configuration, or --preset wind_4kw)")
    if options["--wind-file"] is not None and (options["--wind"] is not None or options["--turbulence"] is not None):
        raise ParameterError("--wind-file", options["--wind-file"], "the file gives the whole wind: not with --wind "
                                                                    "or --turbulence")
    changes: dict = {}
    if options["--wind"] is not None:
        if not options["--wind"] >= 0.0:
            raise ParameterError("--wind", f"{options['--wind']:g} m/s", "a wind speed must be >= 0 m/s")
        changes["mean_speed"] = options["--wind"]
    if options["--wind-file"] is not None:
        changes.update(kind="file", file=options["--wind-file"])
    if options["--turbulence"] is not None:
        changes.update(kind="turbulent", turbulence_intensity=options["--turbulence"])
    if options["--seed"] is not None:
        if options["--turbulence"] is None and drive.wind.kind != "turbulent":
            raise ParameterError("--seed", options["--seed"], "seeds turbulence: give --turbulence TI as well")
        changes["seed"] = options["--seed"]
    try:
        wind = dataclasses.replace(drive.wind, **changes)
    except ParameterError as error:
        option = {"mean_speed": "--wind", "turbulence_intensity": "--turbulence", "seed": "--seed"}.get(error.path, error.path)
        raise ParameterError(option, error.value, error.rule) from None
    return dataclasses.replace(params, drive=dataclasses.replace(drive, wind=wind))
