"""`fts-control tune`: gains found by Optuna over the package's simulate loop, robust over sampled
arms, judged against the time-optimal limit (docs/tuning.md).

A trial sets the search space's gains (:mod:`.tuning_space`) on every one of a fixed set of
sampled runs (a Monte Carlo spec's distributions, :mod:`.montecarlo_sampling`: runs 0..K-1 of the
seed) and simulates each (:func:`fts_control.analysis.summary.simulate_outcome`). The measures of
a trial (:data:`MEASURES`, :func:`score`): ``settling`` and ``iae``, the CVaR at :data:`QUANTILE`
(the mean of the worst 10 %) of the runs' settling times (the later joint's) or summed IAE, a
run that diverges or never settles scoring :data:`FAILED_FACTOR` times the run's length (IAE:
times an error of pi rad on every joint throughout), more than any settled run; ``aice``, the
settled runs' mean AICE (the worst joint's); ``peak_torque``, the settled runs' largest
|applied torque| / tau_max.

One objective (``settling`` or ``iae``) is minimized by CMA-ES; its value is multiplied by
max(1, AICE / (r AICE of the configured gains)) (r the allowed ``chattering_ratio``, default 1),
so a trial may not buy speed with more chattering than that. Several objectives are minimized
together by NSGA-II, with no penalty: a trial with a run that failed is infeasible (its
constraint ``failed_runs`` > 0), and the study's Pareto front is the result
(:mod:`.tuning_pareto` takes its point). Validation re-runs the tuned gains and the configured
ones on runs K..K+N-1: samples never used in tuning.

The trials run in this process, in local worker processes or as tasks of a Dask cluster, all on
one Optuna storage (a journal file or an RDB) that they share.
"""

from __future__ import annotations

import dataclasses
import json
import math
import threading
import time
from dataclasses import dataclass
from functools import partial
from pathlib import Path
from typing import Any, Sequence

import numpy as np
import yaml

from ..core.parameters import ParameterError, SystemConfig
from .montecarlo_sampling import Sample, run_config, sample_run
from .montecarlo_spec import URDF_MODEL, Spec, SpecError, copy_values, parse_spec, read_spec_file
from .pool import pool_map
from .summary import simulate_outcome
from .tuning_pareto import Point, front_table, plot_pareto
from .tuning_space import Dimension

QUANTILE = 0.9
FAILED_FACTOR = 2.0
OBJECTIVES = ("settling", "iae")  # what one objective may be
MEASURES = OBJECTIVES + ("aice", "peak_torque")  # what each of several objectives may be
DEFAULT_SAMPLES = 16
DEFAULT_VALIDATE = 459  # zero failures in 459 runs: failure probability below 1 % with 99 % confidence
DEFAULT_POPULATION = 20  # NSGA-II's population per generation
STUDY_NAME = "fts-control-tune"
CONNECT_TIMEOUT = 10.0  # seconds to reach a Dask scheduler
# The sampled runs with no --spec: the eq 53 arm's masses and inertias within +-20 % (the
# Monte Carlo default) and tau_d's amplitude within 0.5..1.5 of the scenario's; a URDF arm's
# mass scale within +-10 % of its file's instead of the eq 53 arm's.
DEFAULT_DISTRIBUTIONS = {"true_arm_scale": {"uniform": [0.8, 1.2]},
                         "disturbance.amplitude_scale": {"uniform": [0.5, 1.5]}}
URDF_DISTRIBUTIONS = {"scale": {"urdf.mass_scale": {"uniform": [0.9, 1.1]}},
                      "disturbance.amplitude_scale": {"uniform": [0.5, 1.5]}}


class TuneError(ValueError):
    """A tuning that cannot start; the message is one line naming what was wrong."""


def parse_objectives(text: str) -> tuple[str, ...]:
    """``--objective``'s names: one of :data:`OBJECTIVES`, or two or more distinct
    :data:`MEASURES` separated by commas; TuneError names what is wrong."""
    names = tuple(name.strip() for name in text.split(",") if name.strip())
    unknown = [name for name in names if name not in MEASURES]
    if unknown:
        raise TuneError(f"--objective {text}: unknown objective {unknown[0]!r} (one of {', '.join(OBJECTIVES)}, or "
                        f"two or more of {', '.join(MEASURES)} separated by commas)")
    if not names:
        raise TuneError(f"--objective {text!r}: no objective named")
    if "," in text and len(names) < 2:
        raise TuneError(f"--objective {text}: several objectives need two or more names, got {names[0]} alone")
    if len(set(names)) < len(names):
        raise TuneError(f"--objective {text}: an objective is named twice")
    if len(names) == 1 and names[0] not in OBJECTIVES:
        raise TuneError(f"--objective {text}: {names[0]} alone is not a goal (the slowest gains minimize it); "
                        f"pair it with a speed, e.g. --objective settling,{names[0]}")
    return names


def params_document(values: dict[str, Any]) -> str:
    """A complete ROS 2 params file of ``values`` for every node."""
    return yaml.safe_dump({"/**": {"ros__parameters": dict(values)}}, sort_keys=False)


def sampling_spec(config: SystemConfig, spec_path: str | None, directory: Path) -> Spec:
    """The spec whose runs a trial simulates: ``spec_path``'s distributions (default
    :data:`DEFAULT_DISTRIBUTIONS`) around ``config``, written to ``directory``/base.yaml."""
    if spec_path is None:
        document = dict(URDF_DISTRIBUTIONS if config.values["model"] == URDF_MODEL else DEFAULT_DISTRIBUTIONS)
        source = "the default tuning spec"
    else:
        document, source = read_spec_file(Path(spec_path)), spec_path
        given = [key for key in ("params", "set") if key in document]
        if given:
            raise SpecError(f"spec {spec_path}: {' and '.join(repr(k) for k in given)}: a tuning spec samples around "
                            "the configuration being tuned (--params, --set); give only distributions")
    base = directory / "base.yaml"
    base.write_text(params_document(config.values))
    return parse_spec({**document, "params": str(base.resolve())}, source, directory)


@dataclass(frozen=True)
class Problem:
    """What every trial evaluates: the ``samples`` (fixed), the ``dimensions``, the
    ``objectives`` (one: CMA-ES; several: NSGA-II), the configured gains' mean AICE on the samples
    (``reference_aice``) and the ratio to it allowed before one objective's penalty."""

    samples: tuple[Sample, ...]
    dimensions: tuple[Dimension, ...]
    objectives: tuple[str, ...]
    reference_aice: float
    chattering_ratio: float = 1.0  # the AICE allowed, relative to reference_aice, before the penalty starts

    @property
    def several(self) -> bool:
        return len(self.objectives) > 1


@dataclass(frozen=True)
class RunResult:
    """One run: its settling time [s] (None: diverged or not settled), summed IAE, worst joint's
    AICE, peak |applied torque| / tau_max (None when diverged) and the failure score."""

    settling_s: float | None
    iae: float | None
    aice: float | None
    peak_torque_ratio: float | None
    failed_score: dict[str, float]

    @property
    def failed(self) -> bool:
        return self.settling_s is None

    def score(self, objective: str) -> float:
        if self.failed:
            return self.failed_score[objective]
        return self.settling_s if objective == "settling" else self.iae


def gains_of(dimensions: Sequence[Dimension], config_values: dict[str, Any]) -> dict[str, float]:
    """The configured value of every dimension (an element's, or the array's first)."""
    point = {}
    for d in dimensions:
        value = config_values[d.parameter]
        value = value[d.index or 0] if isinstance(value, list) else value
        point[d.key] = float(min(max(value, d.low), d.high))
    return point


def apply_gains(values: dict[str, Any], dimensions: Sequence[Dimension], gains: dict[str, float]) -> dict[str, Any]:
    values = copy_values(values)
    for d in dimensions:
        d.apply(values, gains[d.key])
    return values


def run_sample(sample: Sample, dimensions: Sequence[Dimension], gains: dict[str, float] | None) -> RunResult:
    """Simulate ``sample`` with ``gains`` (None: as sampled); ParameterError if the schema refuses them."""
    values = sample.values if gains is None else apply_gains(sample.values, dimensions, gains)
    config = run_config(dataclasses.replace(sample, values=values))
    outcome = simulate_outcome(config)
    if outcome.diverged or outcome.settling_time_s is None or any(t is None for t in outcome.settling_time_s):
        # twice the run's length; twice an error of pi rad on every joint for the whole run
        failed = {"settling": FAILED_FACTOR * float(config.values["duration"]),
                  "iae": FAILED_FACTOR * config.steps * math.pi * len(config.joint_names)}
        return RunResult(None, None, None, None, failed)
    peak = float(np.max(np.asarray(outcome.max_abs_applied_torque) / config.torque_limit))
    return RunResult(float(max(outcome.settling_time_s)), float(np.sum(outcome.metrics["IAE"])),
                     float(np.max(outcome.metrics["AICE"])), peak, {})


def cvar(scores: Sequence[float], quantile: float = QUANTILE) -> float:
    """The mean of the worst (1 - quantile) share of ``scores`` (at least one)."""
    worst = sorted(scores, reverse=True)[:max(1, math.ceil((1.0 - quantile) * len(scores) - 1e-9))]
    return float(np.mean(worst))


def evaluate(problem: Problem, gains: dict[str, float] | None) -> tuple[tuple[float, ...], dict[str, Any]]:
    """(the trial's objective values, its metrics) of ``gains`` on the problem's samples."""
    results = [run_sample(s, problem.dimensions, gains) for s in problem.samples]
    return score(problem, results)


def score(problem: Problem, results: Sequence[RunResult]) -> tuple[tuple[float, ...], dict[str, Any]]:
    """(one value per objective, the metrics) of a trial's runs: see the module docstring. With
    no run settled, ``aice`` and ``peak_torque`` are inf (the trial is infeasible anyway)."""
    settled = [r for r in results if not r.failed]
    aice = float(np.mean([r.aice for r in settled])) if settled else math.inf
    peak = max((r.peak_torque_ratio for r in settled), default=math.inf)
    measures = {name: cvar([r.score(name) for r in results]) for name in OBJECTIVES}
    measures.update(aice=aice, peak_torque=peak)
    settling = [r.settling_s for r in settled]
    metrics = {"failed_runs": len(results) - len(settled), "runs": len(results),
               **{f"cvar{int(QUANTILE * 100)}_{name}": measures[name] for name in OBJECTIVES},
               "aice_mean": aice if settled else None,
               "settling_p50_s": float(np.median(settling)) if settling else None,
               "settling_max_s": max(settling) if len(settled) == len(results) else None,
               "peak_torque_ratio": peak if settled else None}
    if problem.several:
        return tuple(measures[name] for name in problem.objectives), metrics
    allowed = problem.reference_aice * problem.chattering_ratio
    penalty = max(1.0, aice / allowed) if settled and allowed > 0 else 1.0
    metrics["aice_penalty"] = penalty
    return (measures[problem.objectives[0]] * penalty,), metrics


class Objective:
    """The Optuna objective of a :class:`Problem` (picklable, for the worker processes). Several
    objectives: the trial's constraint ``failed_runs`` is its runs that failed (feasible: 0)."""

    def __init__(self, problem: Problem):
        self.problem = problem

    def __call__(self, trial) -> float | tuple[float, ...]:
        gains = {d.key: trial.suggest_float(d.key, d.low, d.high, log=d.log) for d in self.problem.dimensions}
        try:
            values, metrics = evaluate(self.problem, gains)
        except ParameterError as error:
            trial.set_user_attr("error", str(error))
            raise
        for key, item in metrics.items():
            trial.set_user_attr(key, item)
        if not self.problem.several:
            return values[0]
        trial.set_constraint("failed_runs", metrics["failed_runs"])
        return values


@dataclass(frozen=True)
class StorageSpec:
    """Where the study lives: an Optuna RDB URL (``sqlite:///...``) or a journal file path (made
    absolute, so that workers elsewhere on a shared file system open the same file)."""

    location: str

    def __post_init__(self) -> None:
        if "://" not in self.location:
            object.__setattr__(self, "location", str(Path(self.location).absolute()))

    def open(self):
        import optuna

        if "://" in self.location:
            return optuna.storages.RDBStorage(self.location)
        from optuna.storages.journal import JournalFileBackend

        return optuna.storages.JournalStorage(JournalFileBackend(self.location))


@dataclass(frozen=True)
class Search:
    """How the study searches: its ``objectives`` (one: CMA-ES; several: NSGA-II with
    ``population`` trials a generation), seeded with ``seed`` (None: unseeded)."""

    objectives: tuple[str, ...]
    seed: int | None = None
    population: int = DEFAULT_POPULATION

    def sampler(self):
        import optuna

        if len(self.objectives) > 1:
            return optuna.samplers.NSGAIISampler(population_size=self.population, seed=self.seed)
        return optuna.samplers.CmaEsSampler(seed=self.seed, warn_independent_sampling=False)

    def for_worker(self, worker: int) -> Search:
        """Worker ``worker``'s search: seeded with seed + worker."""
        return dataclasses.replace(self, seed=None if self.seed is None else self.seed + worker)


def open_study(storage: StorageSpec, search: Search, x0: dict[str, float] | None):
    """The study (created, or loaded to resume) with ``search``'s sampler; a new study's first trial
    is ``x0`` (the configured gains). TuneError if the storage cannot be opened or holds a study
    of other objectives."""
    import optuna

    optuna.logging.set_verbosity(optuna.logging.ERROR)
    try:
        backend = storage.open()
        study = optuna.create_study(study_name=STUDY_NAME, storage=backend, directions=["minimize"] * len(search.objectives),
                                    load_if_exists=True, sampler=search.sampler())
        held = study.user_attrs.get("objectives")
        if held is None and not study.trials:
            study.set_user_attr("objectives", list(search.objectives))
    except Exception as error:  # noqa: BLE001 - SQLAlchemy, OSError, optuna's own: all mean 'cannot open'
        reason = str(error).strip().splitlines()[0] if str(error).strip() else type(error).__name__
        raise TuneError(f"--storage {storage.location}: cannot be opened ({reason})") from None
    if (held is not None and tuple(held) != search.objectives) or len(study.directions) != len(search.objectives):
        raise TuneError(f"--storage {storage.location}: its study tunes --objective {','.join(held or ['?'] * len(study.directions))}, "
                        f"not {','.join(search.objectives)} (give another --storage or --out)")
    if x0 is not None and not study.trials:
        study.enqueue_trial(x0)
    return study


def _worker(arguments: tuple[StorageSpec, Search, Problem, int], worker: int) -> int:
    """One worker (a process, or a Dask task): trials of the shared study until it holds ``total``
    finished ones."""
    import optuna
    from optuna.study import MaxTrialsCallback

    storage, search, problem, total = arguments
    study = open_study(storage, search.for_worker(worker), None)
    states = (optuna.trial.TrialState.COMPLETE, optuna.trial.TrialState.FAIL)
    study.optimize(Objective(problem), n_trials=total, callbacks=[MaxTrialsCallback(total, states=states)],
                   catch=(ParameterError,))
    return worker


def _finished(study) -> list:
    import optuna

    states = (optuna.trial.TrialState.COMPLETE, optuna.trial.TrialState.FAIL)
    return study.get_trials(deepcopy=False, states=states)


def connect(scheduler: str):
    """A ``distributed.Client`` of the Dask scheduler at ``scheduler`` (``tcp://host:port``) and the
    threads its workers have; TuneError in one line if it cannot be reached or has no worker."""
    from distributed import Client

    try:
        client = Client(scheduler, timeout=CONNECT_TIMEOUT)
    except Exception as error:  # noqa: BLE001 - OSError (timed out, refused), ValueError (no address), ...
        reason = str(error).strip().splitlines()[0] if str(error).strip() else type(error).__name__
        raise TuneError(f"--scheduler {scheduler}: cannot be reached ({reason})") from None
    threads = sum(client.nthreads().values())
    if threads < 1:
        client.close()
        raise TuneError(f"--scheduler {scheduler}: the cluster has no worker (start `dask worker {scheduler}` first)")
    return client, threads


def run_study(problem: Problem, storage: StorageSpec, search: Search, trials: int, workers: int,
              x0: dict[str, float], progress: bool = True, client=None):
    """Run ``trials`` more trials on ``workers`` local processes (1: in this process), or, with a
    Dask ``client``, as ``workers`` tasks of its cluster; returns the study and the trials per
    second. A bar on stderr shows the trials, the best value (several objectives: the front's
    size) and the time left."""
    from tqdm import tqdm

    study = open_study(storage, search, x0)
    total = len(_finished(study)) + trials
    bar = tqdm(total=trials, desc="trials", unit="trial", disable=not progress, dynamic_ncols=True)
    started = time.perf_counter()
    start_count = total - trials

    def show(study_now) -> None:
        done = len(_finished(study_now)) - start_count
        bar.update(done - bar.n)
        if problem.several:
            bar.set_postfix_str(f"front {len(study_now.best_trials)}")
            return
        try:
            bar.set_postfix_str(f"best {study_now.best_value:.4g}")
        except ValueError:  # no completed trial yet
            pass

    if workers <= 1 and client is None:
        study.optimize(Objective(problem), n_trials=trials, catch=(ParameterError,),
                       callbacks=[lambda study_now, _trial: show(study_now)])
    else:
        stop = threading.Event()

        def poll() -> None:
            while not stop.wait(1.0):
                show(study)

        poller = threading.Thread(target=poll, daemon=True)
        poller.start()
        task = partial(_worker, (storage, search, problem, total))
        try:
            if client is None:
                pool_map(task, list(range(workers)), workers)
            else:
                futures = client.map(task, range(workers), pure=False)
                try:
                    client.gather(futures)
                finally:
                    client.cancel(futures)
        finally:
            stop.set()
            poller.join()
        show(study)
    bar.close()
    elapsed = time.perf_counter() - started
    return study, trials / elapsed if elapsed > 0 else math.inf


def front(study, dimensions: Sequence[Dimension]) -> list[Point]:
    """The study's Pareto front (its feasible non-dominated trials), lowest first objective first."""
    points = [Point(t.number, tuple(t.values), {d.key: t.params[d.key] for d in dimensions}) for t in study.best_trials]
    return sorted(points, key=lambda p: (p.values, p.number))


def feasible_trials(study) -> list:
    """The completed trials whose constraints all hold (one objective: every completed trial)."""
    import optuna

    return [t for t in study.get_trials(deepcopy=False, states=(optuna.trial.TrialState.COMPLETE,))
            if all(c <= 0 for c in t.constraints.values())]


def validation_runs(spec: Spec, seed: int, first: int, count: int) -> list[Sample]:
    return [sample_run(spec, seed, index) for index in range(first, first + count)]


def _validate_one(arguments: tuple[Sample, tuple[Dimension, ...], dict[str, float] | None]) -> RunResult:
    return run_sample(*arguments)


def settled_quantile(settling: np.ndarray, quantile: float) -> float | None:
    """The ``quantile`` of the runs' settling times (inf: never settled), or None where it is a
    run that never settled (or there are no runs)."""
    if not settling.size:
        return None
    if np.all(np.isfinite(settling)):
        return float(np.quantile(settling, quantile))
    # numpy's interpolation gives nan next to an inf; the same linear rule, with an unsettled neighbour
    ordered = np.sort(settling)
    position = (ordered.size - 1) * quantile
    low = int(math.floor(position))
    weight = position - low
    if weight == 0.0:
        value = ordered[low]
    elif not np.isfinite(ordered[low + 1]):
        return None
    else:
        value = ordered[low] + weight * (ordered[low + 1] - ordered[low])
    return float(value) if math.isfinite(value) else None


def validate(samples: Sequence[Sample], dimensions: tuple[Dimension, ...], gains: dict[str, float] | None,
             workers: int, settle_within: float, feasible: float | None) -> dict[str, Any]:
    """The Monte Carlo summary of ``gains`` (None: the configured gains) on fresh ``samples``."""
    items = [(s, dimensions, gains) for s in samples]
    results = pool_map(_validate_one, items, workers) if workers > 1 else [_validate_one(i) for i in items]
    settling = np.array([math.inf if r.failed else r.settling_s for r in results])
    finite = settling[np.isfinite(settling)]
    summary = {
        "runs": len(results), "failed": int(np.sum(~np.isfinite(settling))),
        f"settled_within_{settle_within:g}_s": int(np.sum(settling <= settle_within)),
        "settling_p50_s": settled_quantile(settling, 0.5),
        "settling_p90_s": settled_quantile(settling, 0.9),
        "settling_max_s": float(finite.max()) if finite.size == settling.size and finite.size else None,
        "aice_mean": float(np.mean([r.aice for r in results if not r.failed])) if finite.size else None,
        "peak_torque_ratio": max((r.peak_torque_ratio for r in results if not r.failed), default=None),
    }
    if feasible and summary["settling_p90_s"] is not None:
        summary["p90_ratio_to_feasible"] = summary["settling_p90_s"] / feasible
    return summary


def write_outputs(directory: Path, document: dict[str, Any], tuned_values: dict[str, Any], study,
                  points: Sequence[Point] = ()) -> None:
    """tuned.yaml, tune.json, report.md and convergence.png in ``directory``; with several
    objectives also pareto.png of the front ``points``."""
    (directory / "tuned.yaml").write_text(params_document(tuned_values))
    (directory / "tune.json").write_text(json.dumps(document, indent=2, default=float) + "\n")
    objectives = document["objectives"]
    plot_convergence(study, objectives, directory / "convergence.png")
    if len(objectives) > 1:
        chosen = [p.number for p in points].index(document["best"]["number"])
        plot_pareto([t.values for t in feasible_trials(study)], points, list(document["default"]["value"].values()), chosen, objectives,
                    directory / "pareto.png")
    (directory / "report.md").write_text(report_markdown(document, points))


def plot_convergence(study, objectives: Sequence[str], path: Path) -> Path:
    """Each objective's value of every (feasible) trial and the best so far, one panel each."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    trials = feasible_trials(study)
    figure, axes = plt.subplots(len(objectives), 1, figsize=(7, 1 + 3 * len(objectives)), squeeze=False, sharex=True)
    numbers = [t.number for t in trials]
    for k, (axis, name) in enumerate(zip(axes[:, 0], objectives)):
        values = [t.values[k] for t in trials]
        axis.plot(numbers, values, ".", alpha=0.5, label="trial")
        axis.plot(numbers, np.minimum.accumulate(values) if values else [], "-", label="best so far")
        axis.set_ylabel("objective" if len(objectives) == 1 else name)
        axis.set_yscale("log")
        axis.legend()
        axis.grid(alpha=0.3)
    axes[-1, 0].set_xlabel("trial")
    figure.tight_layout()
    figure.savefig(path, dpi=120)
    plt.close(figure)
    return path


def _cell(value, digits: str = ".3f") -> str:
    return "-" if value is None else format(value, digits)


def report_markdown(document: dict[str, Any], points: Sequence[Point] = ()) -> str:
    limit = document.get("limit") or {}
    feasible = limit.get("feasible_time_s")
    lines = [f"# fts-control tune: {document['trials']} trials, objective {document['objective']}", "",
             f"Tuned on {document['samples']} sampled runs ({document['spec']}); validated on "
             f"{document['validate']} fresh ones. Limit: "
             + (f"feasible minimum time {feasible:.3f} s, "
                + (f"lower bound {limit['lower_bound_s']:.3f} s." if limit.get("lower_bound_s") is not None
                   else "no lower bound (none for a URDF arm: docs/limit.md).")
                if feasible else f"none ({limit.get('error', 'not computed')})."), "",
             "| gains | nominal arm settling [s] | / feasible | validation failed | p50 [s] | p90 [s] | p90 / feasible "
             "| max [s] | AICE mean | peak tau / tau_max |", "|---|---|---|---|---|---|---|---|---|---|"]
    for name in ("tuned", "default"):
        row = document[name]
        v = row.get("validation") or {}
        nominal = row.get("settling_s")
        lines.append(f"| {name} | {_cell(nominal)} | {_cell(nominal / feasible if nominal and feasible else None, '.2f')} "
                     f"| {v.get('failed', '-')} / {v.get('runs', '-')} | {_cell(v.get('settling_p50_s'))} "
                     f"| {_cell(v.get('settling_p90_s'))} | {_cell(v.get('p90_ratio_to_feasible'), '.2f')} "
                     f"| {_cell(v.get('settling_max_s'))} | {_cell(v.get('aice_mean'), '.4f')} "
                     f"| {_cell(v.get('peak_torque_ratio'), '.2f')} |")
    objectives = document["objectives"]
    if len(objectives) > 1:
        chosen = [p.number for p in points].index(document["best"]["number"])
        lines += ["", f"The Pareto front of {len(points)} feasible trials (every run settled). tuned.yaml is trial "
                      f"{document['best']['number']}: {document['choice']}.", "",
                  *front_table(points, list(document["default"]["value"].values()), chosen, objectives),
                  "", "![Pareto front](pareto.png)"]
    lines += ["", "![convergence](convergence.png)", "", "Tuned gains:", ""]
    lines += [f"- `{key}`: {value:.6g}" for key, value in document["best"]["gains"].items()]
    return "\n".join(lines) + "\n"
