"""`fts-control campaign`: N realtime runs per case against mujoco_arm_node, and their distribution.

A case is a parameter file at a driver rate, on a quiet host or beside busy loops (``--busy``
adds each case again with that many ``while True: pass`` processes). Each run is a bring-up
(``--plant mujoco``, recorded); per case the table gives the runs that held, the worst and the
p90 of |e| max after settling, safe episodes, observer restarts, the latency p99 and the arm's
own pauses. Writes DIR/campaign.md, DIR/campaign.json and the worst run of each case as
DIR/<case>/worst.mcap (<case> with '_' for '@' and spaces; the other recordings are removed unless --keep-recordings).
Exit status 0 when every run of every case held.
"""

from __future__ import annotations

import argparse
import json
import shutil
import subprocess
import sys
from collections import Counter
from pathlib import Path

from ..analysis.benchmark_verdict import judge_realtime
from ..analysis.campaign import HOLD_BAND, SETTLED_AFTER, CampaignRun, campaign_json, campaign_run, campaign_table, case_summary
from ..bringup.errors import BringupError
from ..bringup.run import run_graph
from ..bringup.summary import summarize
from ..config_files import scenario_file
from ..core.parameters import ParameterError, build, load_parameter_file
from ..exit_codes import EXIT_FAILED, EXIT_INTERRUPTED, EXIT_OK, EXIT_PARAMETER_ERROR
from ..recording.run_log import LogError, load_run
from .common import add_domain_option, add_priority_option
from .soak import ARM_PRIORITY, BUSY_LOOP


def add_parser(subparsers) -> None:
    parser = subparsers.add_parser("campaign", help="N realtime runs per arm, driver rate and load; their distribution",
                                   description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--case", action="append", required=True, metavar="FILE@HZ",
                        help="a parameter file (or 'scenario1') and the driver rate, e.g. config/panda.yaml@250; repeatable")
    parser.add_argument("--runs", type=int, default=20, metavar="N", help="runs per case (default 20)")
    parser.add_argument("--duration", type=float, default=12.0, metavar="S", help="length of each run [s] (default 12)")
    parser.add_argument("--busy", type=int, default=0, metavar="B",
                        help="also run every case beside B busy loops (default 0: the quiet host only)")
    parser.add_argument("--settled-after", type=float, default=SETTLED_AFTER, metavar="S",
                        help=f"|e| is judged from this time on [s] (default {SETTLED_AFTER:g})")
    parser.add_argument("--band", type=float, default=HOLD_BAND, metavar="RAD",
                        help=f"a run holds when |e| stays within this [rad] (default {HOLD_BAND:g})")
    parser.add_argument("--out", type=Path, required=True, metavar="DIR", help="output directory")
    parser.add_argument("--keep-recordings", action="store_true", help="keep every run's recording, not only the worst")
    add_domain_option(parser)
    add_priority_option(parser)
    parser.set_defaults(handler=run)


def parse_case(text: str) -> tuple[str, str, float]:
    """'FILE@HZ' -> (name, file, rate); ParameterError for a malformed one."""
    path, separator, rate_text = text.rpartition("@")
    try:
        rate = float(rate_text)
    except ValueError:
        rate = float("nan")
    if not separator or not path or not 100.0 <= rate <= 1000.0:
        raise ParameterError(f"--case {text!r}: expected FILE@HZ with a driver rate of 100-1000 Hz")
    file = scenario_file(int(path[len("scenario"):])) if path in ("scenario1", "scenario2") else path
    return f"{Path(path).stem}@{rate:g}", str(file), rate


def one_run(config, name: str, index: int, directory: Path, args: argparse.Namespace) -> CampaignRun:
    """One recorded realtime bring-up against mujoco_arm_node, judged."""
    recording = directory / f"run{index:02d}.mcap"
    recording.unlink(missing_ok=True)
    result = run_graph(config, "realtime", args.domain_id, record=recording, trace=False,
                       log_dir=directory / f"logs{index:02d}", plant="mujoco", priority=args.priority,
                       arm_priority=ARM_PRIORITY if args.priority else None)
    graph = summarize(result)
    recorded = load_run(recording)
    return campaign_run(name, index, graph, judge_realtime(graph, recorded, args.settled_after), str(recording))


def run_case(config, name: str, busy: int, args: argparse.Namespace) -> list[CampaignRun]:
    """The case's runs, each beside ``busy`` busy loops; the worst run's recording kept as worst.mcap."""
    directory = args.out / name.replace("@", "_").replace(" ", "_")
    directory.mkdir(parents=True, exist_ok=True)
    runs = []
    for index in range(args.runs):
        loops = [subprocess.Popen([sys.executable, "-c", BUSY_LOOP]) for _ in range(busy)]
        try:
            run = one_run(config, name, index, directory, args)
        except (BringupError, LogError) as error:
            run = CampaignRun(name, index, None, None, 0, 0, 0, None, 0, None, "", (str(error),))
        finally:
            for loop in loops:
                loop.kill()
                loop.wait()
        runs.append(run)
        state = "held" if run.holds(args.band) else "LOST"
        print(f"{name} run {index + 1}/{args.runs}: {state}, |e| max {run.error_max_rad} "
              f"({run.error_max_with_recoveries_rad} with the arm's recoveries), safe episodes "
              f"{run.safe_episodes}, observer restarts {run.observer_restarts}, latency p99 {run.latency_p99_ms} ms, "
              f"arm pauses {run.arm_pauses}" + "".join(f"; {failure}" for failure in run.failures), flush=True)
    worst = runs[case_summary(runs, args.band)["worst_run"]]
    if worst.recording:
        shutil.copyfile(worst.recording, directory / "worst.mcap")
    if not args.keep_recordings:
        for run in runs:
            if run.recording:
                Path(run.recording).unlink()
    return runs


def parse_cases(texts: list[str]) -> list[tuple[str, str, float]]:
    """Every --case's (name, file, rate) (:func:`parse_case`); where two files share a name (two
    tuned.yaml of other directories) each is named by its path as given. ParameterError for a
    case given twice."""
    cases = [parse_case(text) for text in texts]
    shared = Counter(name for name, _, _ in cases)
    cases = [(f"{text.rpartition('@')[0]}@{rate:g}" if shared[name] > 1 else name, file, rate)
             for text, (name, file, rate) in zip(texts, cases)]
    repeated = sorted(name for name, count in Counter(name for name, _, _ in cases).items() if count > 1)
    if repeated:
        raise ParameterError(f"--case {', '.join(repeated)} given more than once")
    return cases


def run(args: argparse.Namespace) -> int:
    try:
        if args.runs < 1 or args.busy < 0 or not args.duration > args.settled_after:
            raise ParameterError(f"--runs {args.runs} must be >= 1, --busy {args.busy} >= 0 and --duration "
                                 f"{args.duration} above --settled-after {args.settled_after}")
        cases = []
        for name, file, rate in parse_cases(args.case):
            values = load_parameter_file(file) | {"duration": args.duration, "driver.rate": rate}
            cases.append((name, build(values)))
    except (ParameterError, FileNotFoundError) as error:
        print(f"fts-control campaign: {error}", file=sys.stderr)
        return EXIT_PARAMETER_ERROR
    args.out.mkdir(parents=True, exist_ok=True)
    loads = [0] + ([args.busy] if args.busy else [])
    results: dict[str, list[CampaignRun]] = {}
    try:
        for busy in loads:
            for name, config in cases:
                label = name + (f" beside {busy} busy loop{'s' if busy > 1 else ''}" if busy else " quiet")
                results[label] = run_case(config, label, busy, args)
    except KeyboardInterrupt:
        print("fts-control campaign: interrupted; the cases done so far are written", file=sys.stderr)
        status = EXIT_INTERRUPTED
    else:
        status = EXIT_OK if all(run.holds(args.band) for runs in results.values() for run in runs) else EXIT_FAILED
    table = campaign_table(results, args.band)
    (args.out / "campaign.md").write_text(table + "\n")
    (args.out / "campaign.json").write_text(json.dumps(campaign_json(results, args.band), indent=1) + "\n")
    print(table)
    print(f"written: {args.out}/campaign.md, {args.out}/campaign.json, {args.out}/<case>/worst.mcap")
    return status
