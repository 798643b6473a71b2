"""`fts-control study --out DIR [--quick]`: the paper's Section 5 reproduced, every claim checked.

Runs every case of the comparison at every tau_max of the sweep on two worker processes (a
progress bar on stderr), draws the comparison figures as PNG and writes DIR/report.md.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from ..analysis.figures import draw_figures
from ..analysis.study import DEFAULT_TAU_MAX, evaluate_claims, run_study, write_report
from ..core.parameters import build
from ..theory import fixed_time_bounds


def add_parser(subparsers) -> None:
    parser = subparsers.add_parser("study", help="reproduce Section 5: every claim, a tau_max sweep, the options",
                                   description=__doc__)
    parser.add_argument("--out", required=True, metavar="DIR", help="directory for report.md and the PNG figures")
    parser.add_argument("--quick", action="store_true", help="reduced run: 3 s cases, tau_max in {200, inf}, no long runs")
    parser.add_argument("--workers", type=int, default=2, metavar="N", help="worker processes (default 2)")
    parser.set_defaults(handler=run)


def run(args: argparse.Namespace) -> int:
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    print("\n".join(fixed_time_bounds(build({"controller.variant": 1})).lines()), file=sys.stderr)
    result = run_study(quick=args.quick, workers=args.workers)
    figures = draw_figures(result, out)
    command = "fts-control study --out DIR" + (" --quick" if args.quick else "")
    report = write_report(result, out, figures, command)
    for claim in evaluate_claims(result, DEFAULT_TAU_MAX):
        verdict = {True: "holds", False: "does not hold", None: "undecided"}[claim.holds]
        print(f"{verdict:>14}  {claim.text}")
    print(f"wrote {report} and {len(figures)} figures in {result.elapsed:.1f} s (simulation)")
    return 0
