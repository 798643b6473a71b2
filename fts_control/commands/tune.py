"""`fts-control tune`: the controller's gains found by Optuna over the package's simulate loop,
robust over sampled arms, judged against the time-optimal limit (docs/tuning.md). One objective
is searched by CMA-ES; several (--objective settling,aice) by NSGA-II, whose Pareto front is kept.

Writes into DIR: tuned.yaml (a complete params file for the nodes and `fts-control simulate
--params`), tune.json (the tuned trial, its metrics, the validation, the limit; with several
objectives the front), report.md, convergence.png and, with several objectives, pareto.png. The
study lives in DIR/study.journal (or --storage): run again to add trials.
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import math
import sys
from pathlib import Path

from ..core.parameters import ParameterError, build
from ..exit_codes import EXIT_FAILED, EXIT_PARAMETER_ERROR
from .common import add_parameter_options, configured


def add_parser(subparsers) -> None:
    from ..analysis.montecarlo_backends import available_cores
    from ..analysis.tuning import DEFAULT_POPULATION, DEFAULT_SAMPLES, DEFAULT_VALIDATE, MEASURES, OBJECTIVES

    parser = subparsers.add_parser("tune", help="gains found by CMA-ES or NSGA-II over sampled simulations, "
                                                "against the limit",
                                   description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    add_parameter_options(parser)
    parser.add_argument("--space", metavar="SPACE.yaml", help="the gains to tune and their ranges (default: the "
                                                             "surface, reaching, observer and compensator gains, "
                                                             "each within its value / 10 .. * 10)")
    parser.add_argument("--spec", metavar="SPEC.yaml", help="a Monte Carlo spec's distributions to sample the arms "
                                                           "from (default: true_arm_scale U(0.8, 1.2), "
                                                           "disturbance.amplitude_scale U(0.5, 1.5))")
    parser.add_argument("--trials", type=int, required=True, metavar="N", help="trials to run (added to --storage's)")
    parser.add_argument("--out", required=True, metavar="DIR", help="output directory")
    parser.add_argument("--seed", type=int, default=0, metavar="S",
                        help="the sampled arms (runs 0..K-1 of seed S) and the sampler's seed (default 0); the same "
                             "seed gives the same trials on one worker")
    parser.add_argument("--samples", type=int, default=DEFAULT_SAMPLES, metavar="K",
                        help=f"sampled runs per trial (default {DEFAULT_SAMPLES})")
    parser.add_argument("--validate", type=int, default=DEFAULT_VALIDATE, metavar="N",
                        help=f"fresh runs the tuned and the configured gains are validated on (default "
                             f"{DEFAULT_VALIDATE}; 0: none)")
    parser.add_argument("--workers", type=int, metavar="N",
                        help=f"local worker processes sharing the study (default: the cores this process may run "
                             f"on, {available_cores()} here); not with --scheduler")
    parser.add_argument("--scheduler", metavar="tcp://HOST:8786",
                        help="run the trials as tasks of this Dask distributed scheduler's cluster, one per worker "
                             "thread, on the shared --storage (a journal file every worker can open, or an RDB URL)")
    parser.add_argument("--storage", metavar="URL", help="an Optuna RDB URL (sqlite:///study.db) or a journal file to "
                                                        "create or resume the study in (default DIR/study.journal)")
    parser.add_argument("--objective", default="settling", metavar="NAME[,NAME...]",
                        help=f"one of {', '.join(OBJECTIVES)}: what the CVaR 90 %% is taken of, searched by CMA-ES "
                             f"(default settling); or two or more of {', '.join(MEASURES)} separated by commas, "
                             "searched by NSGA-II for their Pareto front (e.g. settling,aice)")
    parser.add_argument("--population", type=int, metavar="N",
                        help=f"several objectives: NSGA-II's trials per generation (default {DEFAULT_POPULATION})")
    parser.add_argument("--chattering-ratio", type=float, metavar="R",
                        help="one objective: the AICE allowed, as a ratio to the configured gains', before a trial's "
                             "value is multiplied by the excess (default 1: no more chattering than now; inf: no "
                             "penalty)")
    parser.add_argument("--limit", metavar="LIMIT.json",
                        help="the limit from `fts-control limit --json` for this arm and its tau_max, instead of "
                             "solving it again (a URDF arm's takes minutes)")
    parser.add_argument("--no-progress", action="store_true", help="no progress bar")
    parser.set_defaults(handler=run)


def _refuse(message: str) -> int:
    print(f"fts-control: {message}", file=sys.stderr)
    return EXIT_PARAMETER_ERROR


def read_limit(path: str, torque_limit) -> dict | str:
    """{feasible_time_s, lower_bound_s} of `fts-control limit --json`'s file, or the one line
    that refuses it (unreadable, not such a file, another tau_max than the arm's)."""
    try:
        document = json.loads(Path(path).read_text())
        feasible, bound, tau_max = document["feasible_time_s"], document.get("lower_bound_s"), document["tau_max"]
    except OSError as error:
        return f"--limit {path}: {error.strerror}"
    except (ValueError, KeyError, TypeError) as error:
        return f"--limit {path}: not the JSON of fts-control limit ({type(error).__name__}: {error})"
    if not isinstance(feasible, (int, float)) or not feasible > 0:
        return f"--limit {path}: feasible_time_s {feasible!r} is not a time"
    if list(map(float, tau_max)) != list(map(float, torque_limit)):
        return f"--limit {path}: its tau_max {tau_max} is not this arm's {list(map(float, torque_limit))}"
    return {"feasible_time_s": float(feasible), "lower_bound_s": bound}


def _refusal(args: argparse.Namespace, objectives: tuple[str, ...]) -> str | None:
    for name in ("trials", "samples", "workers", "population"):
        if getattr(args, name) is not None and getattr(args, name) < 1:
            return f"--{name} {getattr(args, name)} must be at least 1"
    if args.validate < 0:
        return f"--validate {args.validate} must be at least 0"
    if args.chattering_ratio is not None and not args.chattering_ratio > 0:
        return f"--chattering-ratio {args.chattering_ratio} must be > 0"
    if len(objectives) > 1 and args.chattering_ratio is not None:
        return "--chattering-ratio is for one objective; with several, the Pareto front shows the trade"
    if len(objectives) == 1 and args.population is not None:
        return "--population is NSGA-II's, for several objectives (--objective settling,aice)"
    if args.scheduler and args.workers is not None:
        return "--workers is for local runs; with --scheduler the cluster's workers run the trials"
    return None


def run(args: argparse.Namespace) -> int:
    from ..analysis import tuning

    try:
        objectives = tuning.parse_objectives(args.objective)
    except tuning.TuneError as error:
        return _refuse(str(error))
    refusal = _refusal(args, objectives)
    if refusal:
        return _refuse(refusal)
    config = configured(args)
    if config is None:
        return EXIT_PARAMETER_ERROR
    if "peak_torque" in objectives and not all(math.isfinite(t) for t in config.torque_limit):
        return _refuse(f"--objective {args.objective}: peak_torque is |tau| / tau_max, and tau_max "
                       f"{list(map(float, config.torque_limit))} has no limit on some joint")
    given_limit = read_limit(args.limit, config.torque_limit) if args.limit else None
    if isinstance(given_limit, str):
        return _refuse(given_limit)
    client, threads = None, 0
    if args.scheduler:
        try:
            client, threads = tuning.connect(args.scheduler)
        except tuning.TuneError as error:
            return _refuse(str(error))
    try:
        return _tune(args, config, objectives, given_limit, client, threads)
    finally:
        if client is not None:
            client.close()


def _tune(args, config, objectives, given_limit, client, threads) -> int:
    from ..analysis import tuning
    from ..analysis.limit_report import settling_time
    from ..analysis.montecarlo_backends import available_cores
    from ..analysis.montecarlo_sampling import sample_run
    from ..analysis.montecarlo_spec import SpecError
    from ..analysis.tuning_pareto import choose
    from ..analysis.tuning_space import SpaceError, default_space, load_space
    from ..optimal.limit import LimitError, time_optimal_limit

    several = len(objectives) > 1
    chattering = 1.0 if args.chattering_ratio is None else args.chattering_ratio
    search = tuning.Search(objectives, args.seed, args.population or tuning.DEFAULT_POPULATION)
    out = Path(args.out)
    try:
        out.mkdir(parents=True, exist_ok=True)
        dimensions = load_space(args.space, config.values) if args.space else default_space(config.values)
        spec = tuning.sampling_spec(config, args.spec, out)
        samples = tuple(sample_run(spec, args.seed, index) for index in range(args.samples))
        storage = tuning.StorageSpec(args.storage or str(out / "study.journal"))
        tuning.open_study(storage, search, None)
        reference = [tuning.run_sample(sample, dimensions, None) for sample in samples]
    except (SpaceError, SpecError, tuning.TuneError, ParameterError, OSError) as error:
        return _refuse(str(error))
    settled = [r.aice for r in reference if not r.failed]
    problem = tuning.Problem(samples, dimensions, objectives, float(sum(settled) / len(settled)) if settled else 0.0,
                             chattering)
    default_values, default_metrics = tuning.score(problem, reference)
    if given_limit is not None:
        limit_document = given_limit
    else:
        try:
            limit = time_optimal_limit(config)
            limit_document = {"feasible_time_s": limit.feasible_time_s, "lower_bound_s": limit.lower_bound_s}
        except LimitError as error:
            limit_document = {"error": str(error)}
    feasible = limit_document.get("feasible_time_s")
    x0 = tuning.gains_of(dimensions, config.values)
    workers = threads if client is not None else args.workers or available_cores()
    study, rate = tuning.run_study(problem, storage, search, args.trials, workers, x0, progress=not args.no_progress,
                                   client=client)
    points = tuning.front(study, dimensions) if several else []
    if several and points:
        index, rule = choose([p.values for p in points], default_values, objectives)
        best_number, best_values, gains = points[index].number, points[index].values, points[index].gains
        best_metrics = study.trials[best_number].user_attrs
    elif not several and any(t.values is not None for t in study.trials):
        best = study.best_trial
        best_number, best_values, best_metrics = best.number, (best.value,), best.user_attrs
        gains = {d.key: best.params[d.key] for d in dimensions}
        if best_metrics.get("failed_runs") == best_metrics.get("runs"):
            print(f"fts-control tune: no trial settled any of its {best_metrics.get('runs')} runs within "
                  f"{config.values['duration']:g} s (nor did the configured gains' {default_metrics['failed_runs']} "
                  f"of {default_metrics['runs']}); a longer --duration or another --space may", file=sys.stderr)
            return EXIT_FAILED
    else:
        reasons = {t.user_attrs.get("error") for t in study.trials if t.user_attrs.get("error")}
        what = "settled every run" if several and any(t.values for t in study.trials) else "completed"
        print(f"fts-control tune: no trial {what} ({'; '.join(sorted(reasons)) or 'see the study'})", file=sys.stderr)
        return EXIT_FAILED
    tuned_values = tuning.apply_gains(config.values, dimensions, gains)
    tuned = build(tuned_values)
    validation = tuning.validation_runs(spec, args.seed, args.samples, args.validate)
    local = available_cores() if client is not None else workers

    def shown(values):
        return dict(zip(objectives, values)) if several else values[0]

    rows = {}
    for name, point, run_config, values, metrics in (("tuned", gains, tuned, best_values, best_metrics),
                                                     ("default", None, config, default_values, default_metrics)):
        rows[name] = {"value": shown(values), "metrics": metrics, "settling_s": settling_time(run_config),
                      "validation": tuning.validate(validation, dimensions, point, local, spec.settle_within,
                                                    feasible) if validation else None}
    document = {"objective": ",".join(objectives), "objectives": list(objectives), "trials": len(study.trials),
                "trials_per_second": rate, "samples": args.samples, "validate": args.validate,
                "chattering_ratio": None if several or not math.isfinite(chattering) else chattering,
                "seed": args.seed, "spec": spec.source, "backend": f"Dask {args.scheduler}" if client is not None
                else f"{workers} local worker(s)",
                "space": [dataclasses.asdict(d) for d in dimensions], "limit": limit_document,
                "best": {"number": best_number, "value": shown(best_values), "gains": gains}, **rows}
    if several:
        document["sampler"] = {"name": "NSGAIISampler", "population": search.population}
        document["choice"] = rule
        document["pareto"] = [{"number": p.number, "values": dict(zip(objectives, p.values)), "gains": p.gains}
                              for p in points]
    tuning.write_outputs(out, document, tuned.values, study, points)
    report = tuning.report_markdown(document, points).split("\n\n")
    if several:
        print(f"{len(study.trials)} trials ({rate:.2f} trials/s), a Pareto front of {len(points)}; tuned.yaml is "
              f"#{best_number}, {rule}")
        print(report[4])
    else:
        print(f"{len(study.trials)} trials ({rate:.2f} trials/s), best #{best_number}: objective {best_values[0]:.4g} "
              f"(configured gains {default_values[0]:.4g})")
    print(report[2])
    print(f"wrote {out / 'tuned.yaml'}, tune.json, report.md, convergence.png{', pareto.png' if several else ''}")
    return 0
