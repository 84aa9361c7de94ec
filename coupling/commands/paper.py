"""``gearsig paper``: everything the paper shows (Figs. 6-9) and a report, from one command."""
from __future__ import annotations

import sys
import time

from .common import load_source
from .run import prepare_output_directory


def register(subparsers) -> None:
    parser = subparsers.add_parser(
        "paper", help="reproduce the paper: Figs. 6-9 as PNG and a Markdown report",
        description="Run the paper's full-load case, its constant-stiffness case and the load study "
                    "(0 to 100 %% in steps of 10 %%), and write Figs. 6, 7a/b/c, 8, 9 and report.md.")
    parser.add_argument("--out", metavar="DIR", default="paper_results", help="output directory")
    parser.add_argument("--workers", type=int, default=1, help="runs in parallel (processes; default 1)")
    parser.add_argument("--preset", metavar="NAME", help=argparse_suppress())
    parser.add_argument("--config", metavar="FILE", help=argparse_suppress())
    parser.add_argument("--quiet", action="store_true", help="no progress lines on stderr")
    parser.set_defaults(func=run)


def argparse_suppress():
    import argparse
    return argparse.SUPPRESS


def run(args) -> int:
    from ..paper import reproduce_paper
    params = load_source(args)
    out = prepare_output_directory(args.out)
    start = time.perf_counter()

    def on_done(outcome, done, total):
        if not args.quiet:
            state = "done" if outcome.ok else f"FAILED: {outcome.error.splitlines()[0]}"
            print(f"[{done}/{total}] {outcome.name} {state} ({time.perf_counter() - start:.0f} s)", file=sys.stderr)

    written = reproduce_paper(params, out, workers=args.workers, on_done=on_done)
    print(f"wrote {out}: " + ", ".join(p.name for p in written.values()))
    return 0
