"""`fts-control study --out DIR [--quick]`: the paper's Section 5 reproduced, every claim checked.

Runs every case of the comparison at every tau_max of the sweep on worker processes (a progress
bar on stderr), draws the comparison figures as PNG, writes DIR/report.md and prints each claim's
verdict at the default tau_max. Exit status 0 once the report is written, whatever the verdicts
(a claim that does not hold is a finding, not a failure); 2 if DIR cannot be a directory or the
command line is invalid.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from ..analysis.figures import draw_figures
from ..analysis.study import DEFAULT_TAU_MAX, QUICK_DURATION, QUICK_SWEEP, evaluate_claims, run_study, write_report
from ..core.parameters import build
from ..theory import fixed_time_bounds

EXIT_WRITTEN = 0
EXIT_BAD_OUT = 2  # the same status argparse gives a bad command line


def add_parser(subparsers) -> None:
    parser = subparsers.add_parser("study", help="reproduce Section 5: every claim, a tau_max sweep, the options",
                                   description=__doc__)
    parser.add_argument("--out", required=True, type=Path, metavar="DIR", help="directory for report.md and the PNG figures")
    sweep = ", ".join(f"{tau_max:g}" for tau_max in QUICK_SWEEP)
    parser.add_argument("--quick", action="store_true",
                        help=f"reduced run: {QUICK_DURATION:g} s cases, tau_max in {{{sweep}}}, no long runs")
    parser.add_argument("--workers", type=int, default=2, metavar="N", help="worker processes (default 2)")
    parser.set_defaults(handler=run)


def run(args: argparse.Namespace) -> int:
    out: Path = args.out
    problem = "exists and is not a directory" if out.exists() and not out.is_dir() else None
    if problem is None:
        try:
            out.mkdir(parents=True, exist_ok=True)
        except OSError as error:
            problem = f"cannot be created ({error.strerror or error})"
    if problem:
        print(f"fts-control study: --out {out} {problem}; give a directory for report.md and the figures",
              file=sys.stderr)
        return EXIT_BAD_OUT
    print("\n".join(fixed_time_bounds(build({"controller.variant": 1})).lines()), file=sys.stderr)
    result = run_study(quick=args.quick, workers=args.workers)
    figures = draw_figures(result, out)
    command = "fts-control study --out DIR" + (" --quick" if args.quick else "")
    report = write_report(result, out, figures, command)
    for verdict in evaluate_claims(result, DEFAULT_TAU_MAX):
        print(f"{verdict.word:>14}  {verdict.claim.text}")
    print(f"wrote {report} and {len(figures)} figures in {result.elapsed:.1f} s (simulation)")
    return EXIT_WRITTEN
