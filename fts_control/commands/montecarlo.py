"""`fts-control montecarlo`: N closed-loop runs with parameters drawn from a spec of distributions
(docs/montecarlo.md); writes DIR/runs.parquet (or .csv), DIR/report.md and its figures."""

from __future__ import annotations

import argparse
import shlex
import sys
import time
from pathlib import Path
from typing import TextIO

import yaml

from ..analysis.montecarlo_report import failure_rate, write_report
from ..exit_codes import EXIT_FAILED, EXIT_INTERRUPTED, EXIT_PARAMETER_ERROR
from ..analysis.montecarlo import run_montecarlo
from ..analysis.montecarlo_backends import available_cores
from ..analysis.montecarlo_spec import DEFAULT_SPEC, Spec, SpecError, load_spec
from ..analysis.montecarlo_table import write_table

OUTPUTS = ("runs.parquet", "runs.csv", "report.md", "spec.yaml")


class ProgressBar:
    """`\\r`-updated "done/total" text on a terminal (nothing when ``stream`` is not one)."""

    def __init__(self, stream: TextIO, width: int = 30):
        self.stream, self.width = stream, width
        self.enabled = stream.isatty()
        self.started = time.perf_counter()
        self.shown = 0.0

    def __call__(self, done: int, total: int) -> None:
        now = time.perf_counter()
        if not self.enabled or (now - self.shown < 0.1 and done < total):
            return
        self.shown = now
        elapsed = now - self.started
        filled = int(self.width * done / total)
        left = f"{elapsed * (total - done) / done:.0f} s left" if done else ""
        self.stream.write(f"\r[{'#' * filled}{'.' * (self.width - filled)}] {done}/{total} runs  {elapsed:.0f} s  {left}   ")
        self.stream.flush()

    def close(self) -> None:
        if self.enabled:
            self.stream.write("\n")
            self.stream.flush()


def add_parser(subparsers) -> None:
    parser = subparsers.add_parser("montecarlo", help="closed-loop runs with sampled uncertainty, and their report",
                                   description=__doc__)
    parser.add_argument("--spec", metavar="SPEC.yaml",
                        help="distributions of schema parameters (default: scenario 1, controller 1, the true arm's "
                             "masses and inertias scaled by U(0.8, 1.2), the controller's nominal model the paper's)")
    parser.add_argument("--runs", type=int, required=True, metavar="N", help="number of runs")
    parser.add_argument("--seed", type=int, required=True, metavar="S", help="run i draws from numpy.random.default_rng([S, i])")
    parser.add_argument("--duration", type=float, metavar="S", help="run length [s] (default: the spec's, else 10 s)")
    parser.add_argument("--out", required=True, metavar="DIR", help="output directory")
    parser.add_argument("--workers", type=int, metavar="N",
                        help=f"local workers (default: the cores this process may run on, {available_cores()} here; "
                             "1: this process alone): threads of this process when every run is a compiled loop, "
                             "else processes; not with --scheduler")
    parser.add_argument("--scheduler", metavar="tcp://HOST:8786",
                        help="run the chunks on this Dask distributed scheduler (on the cluster's workers)")
    parser.add_argument("--chunk-size", type=int, metavar="N", help="runs per task (default: about 8 tasks per worker, at most 25 runs)")
    parser.add_argument("--format", choices=("parquet", "csv"), default="parquet", help="table format (default parquet)")
    parser.add_argument("--settle-within", type=float, metavar="S",
                        help="a run that has not settled by then fails (default: the spec's settle_within, else 1 s)")
    parser.add_argument("--overwrite", action="store_true", help="replace the outputs of an earlier run in DIR")
    parser.set_defaults(handler=run)


def _refusal(args: argparse.Namespace) -> str | None:
    if args.runs < 1:
        return f"--runs {args.runs} must be >= 1"
    if args.seed < 0:
        return f"--seed {args.seed} must be >= 0"
    if args.workers is not None and args.workers < 1:
        return f"--workers {args.workers} must be >= 1"
    if args.chunk_size is not None and args.chunk_size < 1:
        return f"--chunk-size {args.chunk_size} must be >= 1"
    if args.scheduler and args.workers is not None:
        return "--workers is for local runs; with --scheduler the cluster's workers run the chunks"
    out = Path(args.out)
    if out.exists() and not out.is_dir():
        return f"--out {out} is not a directory"
    existing = [name for name in OUTPUTS if (out / name).exists()]
    if existing and not args.overwrite:
        return f"--out {out} already holds {', '.join(existing)} (pass --overwrite to replace them)"
    return None


def _details(spec: Spec, args: argparse.Namespace, workers: int, elapsed: float) -> list[str]:
    backend = f"Dask scheduler {args.scheduler}" if args.scheduler else f"{workers} local worker(s)"
    command = ["fts-control", "montecarlo", "--spec", "spec.yaml", "--runs", str(args.runs), "--seed", str(args.seed),
               "--duration", f"{spec.base['duration']:g}", "--out", "DIR"]
    sampled = ", ".join(f"`{'scale: ' if t.mode == 'scale' else ''}{t.key}` {t.distribution.kind}" for t in spec.targets) or "nothing"
    return [
        f"spec: {spec.source} (copied to spec.yaml); seed {args.seed}; run i draws from `numpy.random.default_rng([{args.seed}, i])`",
        f"sampled: {sampled}",
        f"runs: {args.runs} of {spec.base['duration']:g} s (scenario {spec.base['scenario']}, controller {spec.base['controller.variant']} "
        "unless sampled)",
        f"wall time: {elapsed:.1f} s on {backend} ({elapsed / args.runs * 1e3:.0f} ms per run)",
        f"again: `{shlex.join(command)}`",
    ]


def run(args: argparse.Namespace) -> int:
    try:
        return _run(args)
    except KeyboardInterrupt:
        print(file=sys.stderr)
        return EXIT_INTERRUPTED


def _run(args: argparse.Namespace) -> int:
    refusal = _refusal(args)
    try:
        if refusal:
            raise SpecError(refusal)
        spec = load_spec(args.spec).with_overrides(duration=args.duration, settle_within=args.settle_within)
    except SpecError as error:
        print(f"fts-control: {error}", file=sys.stderr)
        return EXIT_PARAMETER_ERROR
    if args.runs % spec.grid_points:
        print(f"fts-control: note: --runs {args.runs} is not a multiple of the {spec.grid_points} grid points; "
              "the first points get one run more", file=sys.stderr)
    out = Path(args.out)
    workers = available_cores() if args.workers is None else args.workers
    progress = ProgressBar(sys.stderr)
    started = time.perf_counter()
    try:
        columns = run_montecarlo(spec, args.seed, args.runs, workers=workers, scheduler=args.scheduler,
                                 chunk_size=args.chunk_size, progress=progress)
    except SpecError as error:
        print(f"fts-control: {error}", file=sys.stderr)
        return EXIT_PARAMETER_ERROR
    except OSError as error:  # the scheduler is unreachable
        progress.close()
        print(f"fts-control: --scheduler {args.scheduler}: {error}", file=sys.stderr)
        return EXIT_FAILED
    elapsed = time.perf_counter() - started
    progress.close()
    out.mkdir(parents=True, exist_ok=True)
    table_path = write_table(columns, out / f"runs.{args.format}")
    header = f"# fts-control montecarlo spec ({spec.source}); run with --seed {args.seed} --runs {args.runs}\n"
    document = dict(spec.document if args.spec else DEFAULT_SPEC)
    if "params" in document:  # relative to the spec's directory
        document["params"] = str((Path(spec.source).parent / document["params"]).resolve())
    if all(t.parameter != "duration" for t in spec.targets):
        document["set"] = {**(document.get("set") or {}), "duration": spec.base["duration"]}
    document["settle_within"] = spec.settle_within
    (out / "spec.yaml").write_text(header + yaml.safe_dump(document, sort_keys=False))
    report = write_report(
        columns, out, joint_names=spec.joint_names, parameter_columns=spec.parameter_columns,
        grid_columns=[c for t in spec.grids for c in t.columns], settle_within=spec.settle_within,
        settling_band=spec.base["metrics.settling_band"], duration=spec.base["duration"],
        title=f"Monte Carlo: {args.runs} runs", details=_details(spec, args, workers, elapsed),
    )
    rate = failure_rate(columns)
    print(f"{args.runs} runs in {elapsed:.1f} s ({elapsed / args.runs * 1e3:.0f} ms per run); "
          f"failed (not settled within {spec.settle_within:g} s, or diverged): {rate.failures}/{rate.runs} = "
          f"{100 * rate.rate:.1f} % (95 % Wilson [{100 * rate.low:.1f}, {100 * rate.high:.1f}] %)")
    print(f"wrote {table_path}, {report}")
    return 0
