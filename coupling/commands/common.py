"""Options and helpers that several sub-commands share."""
from __future__ import annotations

import argparse
import json
import sys

from ..parameters import DrivetrainParameters


def add_source_arguments(parser: argparse.ArgumentParser) -> None:
    """``--preset NAME`` or ``--config FILE`` (default: the paper's preset)."""
    group = parser.add_mutually_exclusive_group()
    group.add_argument("--preset", metavar="NAME", help="a named parameter set (default: daneshi_far_2012)")
    group.add_argument("--config", metavar="FILE", help="a TOML configuration file (see examples/)")


def load_source(args: argparse.Namespace) -> DrivetrainParameters:
    """The parameters that ``--preset`` or ``--config`` names."""
    from ..config import load_config
    from ..presets import get_preset
    if getattr(args, "config", None):
        return load_config(args.config)
    return get_preset(args.preset or "daneshi_far_2012")


def print_json(obj) -> None:
    json.dump(obj, sys.stdout, indent=2, allow_nan=False)
    sys.stdout.write("\n")
