"""`fts-control study --out DIR [--quick] [--params FILE]`: the paper's Section 5 reproduced, every
claim checked, and controllers 1-4 under the same sampled uncertainty.

Without --params: every case of the comparison at every tau_max of the sweep, on worker
processes (a progress bar on stderr), then the robustness runs (--robustness-spec, default
config/montecarlo_masses.yaml, through the Monte Carlo engine); draws the figures as PNG, writes
DIR/report.md and prints each claim's verdict at the default tau_max and each controller's
robustness. With --params FILE (config/ur5.yaml, config/panda.yaml or any params file): the parts
that carry over to that arm, controllers 1-4 against tau_max and their robustness; the paper's
numeric claims are not judged (the report says so). Exit status 0 once the report is written,
whatever the verdicts (a claim that does not hold is a finding, not a failure); 2 if DIR cannot
be a directory, the params file or the spec is refused, or the command line is invalid.
"""

from __future__ import annotations

import argparse
import shlex
import sys
from pathlib import Path

from ..analysis import arm_study
from ..analysis.figures import draw_arm_figures, draw_figures
from ..analysis.robustness import DEFAULT_SEED, answer, plan, read_spec
from ..analysis.sampling_study import sampling_rows, sampling_section
from ..analysis.study_cases import DEFAULT_TAU_MAX, QUICK_DURATION, QUICK_ROBUSTNESS_RUNS, QUICK_SWEEP, ROBUSTNESS_RUNS
from ..analysis.study_claims import evaluate_claims
from ..analysis.study_report import write_report
from ..analysis.study_runs import progress_bar, run_study
from ..config_files import scenario_file
from ..core.parameters import ParameterError, build, load_parameter_file
from ..analysis.montecarlo_spec import SpecError
from ..analysis.theory import fixed_time_bounds

EXIT_WRITTEN = 0
EXIT_BAD_OUT = 2  # the same status argparse gives a bad command line
ROBUSTNESS_SPEC = "robustness-spec.yaml"  # with --params and no --robustness-spec: the spec the study wrote and ran


def add_parser(subparsers) -> None:
    parser = subparsers.add_parser("study", help="reproduce Section 5: every claim, a tau_max sweep, the options, "
                                   "the robustness of controllers 1-4", description=__doc__)
    parser.add_argument("--out", required=True, type=Path, metavar="DIR", help="directory for report.md and the PNG figures")
    sweep = ", ".join(f"{tau_max:g}" for tau_max in QUICK_SWEEP)
    parser.add_argument("--quick", action="store_true",
                        help=f"reduced run: {QUICK_DURATION:g} s cases, tau_max in {{{sweep}}}, no long runs, "
                             f"{QUICK_ROBUSTNESS_RUNS} robustness runs per controller "
                             f"(with --params: {arm_study.QUICK_DURATION:g} s runs, {arm_study.QUICK_ROBUSTNESS_RUNS} per controller)")
    parser.add_argument("--params", type=Path, metavar="FILE",
                        help="study this arm (a params file, e.g. config/ur5.yaml) instead of the paper's Section 5")
    parser.add_argument("--duration", type=float, metavar="S",
                        help="with --params: run length [s] (default: the file's; --quick: "
                             f"{arm_study.QUICK_DURATION:g} s)")
    parser.add_argument("--seed", type=int, default=DEFAULT_SEED, metavar="S",
                        help=f"robustness run i draws from numpy.random.default_rng([S, i]) (default {DEFAULT_SEED})")
    parser.add_argument("--robustness-runs", type=int, metavar="N",
                        help=f"sampled arms per controller; 0: no robustness section (default {ROBUSTNESS_RUNS}, "
                             f"--quick {QUICK_ROBUSTNESS_RUNS}; with --params {arm_study.ROBUSTNESS_RUNS}, "
                             f"--quick {arm_study.QUICK_ROBUSTNESS_RUNS})")
    parser.add_argument("--robustness-spec", type=Path, metavar="SPEC.yaml",
                        help="the sampled uncertainty, a fts-control montecarlo spec without controller.variant "
                             "(default: config/montecarlo_masses.yaml; with --params: the arm's masses +-30 %%, "
                             "tau_max 0.75-1 x its limits)")
    parser.add_argument("--workers", type=int, default=2, metavar="N", help="worker processes (default 2)")
    parser.set_defaults(handler=run)


def _refuse(message: str) -> int:
    print(f"fts-control study: {message}", file=sys.stderr)
    return EXIT_BAD_OUT


def _out_problem(out: Path) -> str | None:
    if out.exists() and not out.is_dir():
        return f"--out {out} exists and is not a directory; give a directory for report.md and the figures"
    try:
        out.mkdir(parents=True, exist_ok=True)
    except OSError as error:
        return f"--out {out} cannot be created ({error.strerror or error}); give a directory for report.md and the figures"
    return None


def _command(args: argparse.Namespace) -> str:
    words = ["fts-control", "study", "--out", "DIR"]
    if args.params:
        words += ["--params", str(args.params)]
    if args.quick:
        words.append("--quick")
    if args.duration is not None:
        words += ["--duration", f"{args.duration:g}"]
    if args.robustness_spec:
        words += ["--robustness-spec", str(args.robustness_spec)]
    if args.robustness_runs is not None:
        words += ["--robustness-runs", str(args.robustness_runs)]
    if args.seed != DEFAULT_SEED:
        words += ["--seed", str(args.seed)]
    return shlex.join(words)


def run(args: argparse.Namespace) -> int:
    if args.duration is not None and args.params is None:
        return _refuse("--duration applies to --params studies; the paper's runs keep Section 5's lengths")
    if args.workers < 1:
        return _refuse(f"--workers {args.workers} must be >= 1")
    if args.robustness_runs is not None and args.robustness_runs < 0:
        return _refuse(f"--robustness-runs {args.robustness_runs} must be >= 0")
    arm = None
    try:
        if args.params:
            arm = arm_study.read_arm(args.params)
    except (ParameterError, FileNotFoundError, OSError) as error:
        return _refuse(f"--params {args.params}: {error}")
    if args.params:
        defaults = (arm_study.QUICK_ROBUSTNESS_RUNS, arm_study.ROBUSTNESS_RUNS)
        duration = args.duration if args.duration is not None else (
            min(arm_study.QUICK_DURATION, arm.duration) if args.quick else None)
    else:
        defaults = (QUICK_ROBUSTNESS_RUNS, ROBUSTNESS_RUNS)
        duration = QUICK_DURATION if args.quick else None
    runs = args.robustness_runs if args.robustness_runs is not None else defaults[0 if args.quick else 1]
    robustness = None
    generated = runs and arm is not None and args.robustness_spec is None
    try:
        if runs:
            spec = (arm_study.default_spec(arm, args.out / ROBUSTNESS_SPEC) if generated
                    else read_spec(args.robustness_spec))
            robustness = plan(spec, args.seed, runs, duration)
    except SpecError as error:
        return _refuse(str(error))
    problem = _out_problem(args.out)
    if problem:
        return _refuse(problem)
    if generated:
        arm_study.write_spec(robustness.spec)
    if arm is not None:
        return _run_arm(args, arm, duration, robustness)
    print("\n".join(fixed_time_bounds(build({"controller.variant": 1})).lines()), file=sys.stderr)
    result = run_study(quick=args.quick, workers=args.workers, robustness=robustness)
    figures = draw_figures(result, args.out)
    report = write_report(result, args.out, figures, _command(args))
    for verdict in evaluate_claims(result, DEFAULT_TAU_MAX):
        print(f"{verdict.word:>14}  {verdict.claim.text}")
    _print_robustness(result.robustness)
    _add_sampling_section(report, load_parameter_file(scenario_file(1)), args)
    print(f"wrote {report} and {len(figures)} figures in {result.elapsed:.1f} s (simulation)")
    return EXIT_WRITTEN


def _run_arm(args: argparse.Namespace, arm: arm_study.Arm, duration: float | None, robustness) -> int:
    result = arm_study.run_arm_study(arm, quick=args.quick, duration=duration, workers=args.workers,
                                     progress=progress_bar, robustness=robustness)
    figures = draw_arm_figures(result, args.out)
    report = arm_study.write_arm_report(result, args.out, figures, _command(args))
    print(f"{arm.params}: {len(arm.joint_names)} joints; Section 5's claims are for the 2-link benchmark and "
          "not judged (report.md says so)")
    for variant in arm_study.VARIANTS:
        print(f"controller {variant}: settling at the arm's limits {arm_study.slower_settling_text(result.run(variant), arm.joint_names)}")
    _print_robustness(result.robustness)
    _add_sampling_section(report, load_parameter_file(args.params), args)
    print(f"wrote {report} and {len(figures)} figures in {result.elapsed:.1f} s (simulation)")
    return EXIT_WRITTEN


def _add_sampling_section(report: Path, values: dict, args: argparse.Namespace) -> None:
    """The report's section on control periods and discretization (analysis/sampling_study.py)."""
    rows = sampling_rows(values, quick=args.quick, duration=args.duration)
    with report.open("a") as stream:
        stream.write("\n" + sampling_section(rows, _command(args)))
    settled = [row for row in rows if row.refused is None and not row.diverged and row.settling_s is not None]
    print(f"sampling: {len(settled)} of {len(rows)} period/scheme/sampling runs settle (report.md)")


def _print_robustness(result) -> None:
    if result is None:
        return
    for item in result.outcomes():
        print(f"robustness: {answer(item, result.reference.settle_within)}")
