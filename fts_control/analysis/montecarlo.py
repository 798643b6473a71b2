"""Monte Carlo robustness runs: closed loops of :func:`fts_control.simulation.loop.simulate` with
parameters drawn from a spec of distributions over the parameter schema (docs/montecarlo.md).

Run i of seed S draws its parameters from ``numpy.random.default_rng([S, i])``, so a run is the
same whatever the chunking, the worker count or the backend. :func:`run_chunk` is the pure task
``(spec, seed, indices) -> rows`` that local threads (compiled loops release the GIL), a local
process pool and a Dask cluster all run; the table is sorted by run index. A run is one call of
:func:`fts_control.analysis.summary.simulate_outcome` (no trace is recorded). No ROS, no files (the spec is read by :func:`load_spec`).
"""

from __future__ import annotations

import dataclasses
import difflib
import math
import os
import re
from concurrent.futures import ThreadPoolExecutor, as_completed
from dataclasses import dataclass
from functools import partial
from multiprocessing import get_context
from pathlib import Path
from typing import Any, Callable, Iterable, Mapping, Sequence

import numpy as np
import yaml

from ..config_files import scenario_file
from ..core.models import manipulator_terms, nominal_terms
from ..core.parameters import (
    NOMINAL_ARM, PARAMETERS, URDF_MODEL, ParameterError, SystemConfig, arm_model, build, load_parameter_file,
    validate,
)
from .metrics import performance_metrics
from ..simulation.loop import simulate
from .summary import simulate_outcome

DEFAULT_SETTLE_WITHIN = 1.0  # [s]: a run fails if it has not settled by then (or diverged)

# With no --spec: scenario 1, controller 1, the true arm's masses and inertias within +-20 %.
DEFAULT_SPEC: dict[str, Any] = {
    "set": {"scenario": 1, "controller.variant": 1},
    "true_arm_scale": {"uniform": [0.8, 1.2]},
}

DISTRIBUTIONS = ("uniform", "normal", "grid")
SECTIONS = ("params", "set", "scale", "true_arm_scale", "settle_within")
TRUE_ARM_SCALE = "true_arm_scale"
# The schema parameters that true_arm_scale multiplies on the true arm.
TRUE_ARM_PARAMETERS = ("arm.masses", "arm.inertias")
# The per-joint metrics of fts_control.analysis.metrics (eq 57-61), named once there.
METRIC_NAMES = tuple(performance_metrics(np.zeros((2, 1)), np.zeros((2, 1))))

NOISE_SEED = "noise.seed"  # drawn per run (sample_run) unless the spec gives it

_ELEMENT = re.compile(r"^(?P<name>[^\[\]]+)\[(?P<index>\d+)\]$")


class SpecError(ValueError):
    """A malformed Monte Carlo spec or run; the message is one line naming the key and the value."""


@dataclass(frozen=True)
class Distribution:
    """``kind`` 'uniform' (a, b = lo, hi), 'normal' (a, b = mean, std) or 'grid' (``points``).

    a and b are float arrays of shape () (one value) or (n,) (one per joint). ``independent``:
    scalar arguments on a per-joint parameter draw one value per joint instead of one shared.
    """

    kind: str
    a: np.ndarray | None = None
    b: np.ndarray | None = None
    points: tuple = ()
    independent: bool = False

    def per_joint_arguments(self) -> bool:
        if self.kind == "grid":
            return any(isinstance(p, tuple) for p in self.points)
        return self.a.ndim == 1


@dataclass(frozen=True)
class Target:
    """One sampled quantity: ``key`` as written in the spec, the schema ``parameter``, the joint
    ``index`` of an element (``arm.masses[0]``) or None, ``mode`` 'value', 'scale' or
    'true_arm_scale', and ``width``: 1 (one number for the parameter or element) or n (one per joint).
    """

    key: str
    parameter: str
    index: int | None
    mode: str
    distribution: Distribution
    width: int

    @property
    def columns(self) -> tuple[str, ...]:
        name = f"scale({self.key})" if self.mode == "scale" else self.key
        return (name,) if self.width == 1 else tuple(f"{name}[{j}]" for j in range(self.width))


@dataclass(frozen=True)
class Spec:
    """A parsed spec. ``base``: every schema parameter after the params file and ``set``;
    ``targets`` in spec order (the order of the draws); ``document``: the spec as read."""

    source: str
    base: dict[str, Any]
    targets: tuple[Target, ...]
    settle_within: float
    document: dict[str, Any]

    @property
    def joint_names(self) -> tuple[str, ...]:
        return tuple(self.base["joint_names"])

    @property
    def grids(self) -> tuple[Target, ...]:
        return tuple(t for t in self.targets if t.distribution.kind == "grid")

    @property
    def grid_points(self) -> int:
        """P, the number of points of the Cartesian product of every grid (1 without grids)."""
        return math.prod(len(t.distribution.points) for t in self.grids)

    @property
    def parameter_columns(self) -> tuple[str, ...]:
        return tuple(column for target in self.targets for column in target.columns)

    def with_overrides(self, duration: float | None = None, settle_within: float | None = None) -> Spec:
        """The spec with the command line's --duration and --settle-within applied."""
        base = dict(self.base)
        if duration is not None:
            base["duration"] = duration
            try:
                base = validate(base)
            except ParameterError as error:
                raise SpecError(f"--duration: {error}") from None
        if settle_within is not None and not settle_within > 0:
            raise SpecError(f"--settle-within {settle_within} must be > 0 s")
        return dataclasses.replace(self, base=base,
                                   settle_within=self.settle_within if settle_within is None else settle_within)


# ----------------------------------------------------------------------------------------- parsing

def load_spec(path: str | Path | None) -> Spec:
    """Parse the spec file at ``path``, or :data:`DEFAULT_SPEC` when ``path`` is None."""
    if path is None:
        return parse_spec(DEFAULT_SPEC, "the default spec", Path.cwd())
    path = Path(path)
    return parse_spec(read_spec_file(path), str(path), path.parent)


def read_spec_file(path: Path, source: str | None = None) -> dict[str, Any]:
    """The mapping the YAML file at ``path`` holds; SpecError, naming ``source`` (default: the
    path), if it cannot be read or is not a mapping."""
    source = str(path) if source is None else source
    try:
        document = yaml.safe_load(path.read_text())
    except (OSError, yaml.YAMLError) as error:
        reason = str(error).replace("\n", " ")
        raise SpecError(f"cannot read spec {source}: {reason}") from None
    if not isinstance(document, Mapping):
        raise SpecError(f"spec {source}: expected a mapping of parameter names to distributions, got {document!r}")
    return dict(document)


def parse_spec(document: Any, source: str, directory: Path) -> Spec:
    """Check ``document`` and resolve it against the schema; raises :class:`SpecError`."""
    prefix = f"spec {source}"
    if not isinstance(document, Mapping):
        raise SpecError(f"{prefix}: expected a mapping of parameter names to distributions, got {document!r}")
    document = dict(document)
    base = _base_values(document, prefix, directory)
    settle_within = document.get("settle_within", DEFAULT_SETTLE_WITHIN)
    if isinstance(settle_within, bool) or not isinstance(settle_within, (int, float)) or not settle_within > 0:
        raise SpecError(f"{prefix}: 'settle_within' = {settle_within!r} must be a time > 0 s")
    entries: list[tuple[str, str, Any]] = []
    for key, value in document.items():
        if key == "scale":
            if not isinstance(value, Mapping):
                raise SpecError(f"{prefix}: 'scale' must map parameter names to distributions of factors, got {value!r}")
            entries += [("scale", str(k), v) for k, v in value.items()]
        elif key == TRUE_ARM_SCALE:
            entries.append((TRUE_ARM_SCALE, key, value))
        elif key not in SECTIONS:
            entries.append(("value", str(key), value))
    targets: list[Target] = []
    touched: dict[tuple[str, int], str] = {}
    for mode, key, value in entries:
        target = _target(mode, key, value, base, prefix)
        if target.mode != TRUE_ARM_SCALE:
            if target.parameter in (document.get("set") or {}) and mode == "value":
                raise SpecError(f"{prefix}: '{key}' is both set and sampled; keep one")
            current = base[target.parameter]
            elements = range(len(current)) if isinstance(current, list) and target.index is None else [target.index or 0]
            label = f"scale: {key}" if mode == "scale" else key
            for j in elements:
                other = touched.setdefault((target.parameter, j), label)
                if other != label:
                    raise SpecError(f"{prefix}: '{label}' and '{other}' both sample {target.parameter}; keep one")
        targets.append(target)
    spec = Spec(source, base, tuple(targets), float(settle_within), document)
    for target in targets:
        _check_support(spec, target, prefix)
    return spec


def _base_values(document: dict[str, Any], prefix: str, directory: Path) -> dict[str, Any]:
    overrides = document.get("set", {}) or {}
    if not isinstance(overrides, Mapping):
        raise SpecError(f"{prefix}: 'set' must map parameter names to values, got {overrides!r}")
    try:
        if "params" in document:
            path = Path(document["params"])
            values = load_parameter_file(path if path.is_absolute() else directory / path)
        else:
            values = load_parameter_file(scenario_file(overrides.get("scenario", 1)))
        values.update(overrides)
        return validate(values)
    except (ParameterError, FileNotFoundError) as error:
        raise SpecError(f"{prefix}: base parameters: {error}") from None


def _target(mode: str, key: str, value: Any, base: dict[str, Any], prefix: str) -> Target:
    where = f"{prefix}: '{key}'" if mode != "scale" else f"{prefix}: 'scale: {key}'"
    if mode == TRUE_ARM_SCALE:
        name, index = TRUE_ARM_SCALE, None
    else:
        match = _ELEMENT.match(key)
        name, index = (match["name"], int(match["index"])) if match else (key, None)
        if name not in PARAMETERS:
            close = difflib.get_close_matches(name, PARAMETERS, n=1)
            hint = f"; did you mean '{close[0]}'?" if close else ""
            raise SpecError(f"{where}: unknown parameter '{name}' (fts-control params lists them){hint}")
    parameter = PARAMETERS.get(name)
    is_array = parameter is not None and parameter.kind.endswith("array")
    if is_array and not base[name]:
        raise SpecError(f"{where}: '{name}' is empty in the base parameters: give it one value per joint in the "
                        "params file to sample it, or under 'set' to scale it with 'scale:'")
    if index is not None:
        if not is_array:
            raise SpecError(f"{where}: '{name}' is not an array, it has no element [{index}]")
        if index >= len(base[name]):
            raise SpecError(f"{where}: index {index} is out of range for '{name}' of {len(base[name])} values")
    distribution = _distribution(value, where)
    numeric = mode == TRUE_ARM_SCALE or parameter.kind in ("double", "double_array")
    if distribution.kind != "grid" and not numeric:
        raise SpecError(f"{where}: '{name}' is a {parameter.kind} parameter; sample it with {{grid: [...]}}")
    if mode == "scale" and parameter.kind not in ("double", "double_array"):
        raise SpecError(f"{where}: '{name}' is a {parameter.kind} parameter; only numbers can be scaled")
    scalar_target = mode == TRUE_ARM_SCALE or index is not None or not is_array
    if scalar_target and (distribution.independent or distribution.per_joint_arguments()):
        raise SpecError(f"{where}: takes one value; per-joint arguments and 'independent' apply to whole per-joint arrays")
    length = len(base[name]) if is_array and index is None else 1
    if distribution.per_joint_arguments():
        sizes = {len(p) for p in distribution.points if isinstance(p, tuple)} if distribution.kind == "grid" else {distribution.a.size}
        if sizes != {length}:
            raise SpecError(f"{where}: {distribution.kind} arguments have {sorted(sizes)[0]} values, expected {length} "
                            f"(one per entry of '{name}'{', one per joint in joint_names' if parameter.per_joint else ''})")
    wide = not scalar_target and (distribution.independent or distribution.per_joint_arguments())
    return Target(key, name, index, mode, distribution, length if wide else 1)


def _distribution(value: Any, where: str) -> Distribution:
    usage = "write {uniform: [lo, hi]}, {normal: [mean, std]} or {grid: [v1, v2, ...]}"
    if not isinstance(value, Mapping):
        raise SpecError(f"{where}: {value!r} is not a distribution; {usage}")
    kinds = [k for k in value if k in DISTRIBUTIONS]
    extra = sorted(set(value) - set(DISTRIBUTIONS) - {"independent"})
    if len(kinds) != 1 or extra:
        raise SpecError(f"{where}: {dict(value)!r} is not a distribution; {usage} (optionally with independent: true)")
    kind, arguments = kinds[0], value[kinds[0]]
    independent = value.get("independent", False)
    if not isinstance(independent, bool):
        raise SpecError(f"{where}: 'independent' = {independent!r} must be true or false")
    if kind == "grid":
        if not isinstance(arguments, list) or not arguments:
            raise SpecError(f"{where}: grid = {arguments!r} must be a non-empty list of values")
        if independent:
            raise SpecError(f"{where}: a grid takes its points as given; 'independent' applies to uniform and normal")
        points = tuple(tuple(p) if isinstance(p, list) else p for p in arguments)
        for point in points:
            items = point if isinstance(point, tuple) else (point,)
            if any(isinstance(item, (list, dict, tuple)) or item is None for item in items):
                raise SpecError(f"{where}: grid point {point!r} must be a value or a list of values")
        return Distribution(kind, points=points)
    names = ("lo", "hi") if kind == "uniform" else ("mean", "std")
    if not isinstance(arguments, list) or len(arguments) != 2:
        raise SpecError(f"{where}: {kind} = {arguments!r} must be [{names[0]}, {names[1]}]")
    a, b = (_numbers(argument, f"{where}: {kind} {label}") for argument, label in zip(arguments, names))
    if a.shape != b.shape and a.ndim and b.ndim:
        raise SpecError(f"{where}: {kind} {names[0]} has {a.size} values and {names[1]} {b.size}")
    a, b = np.broadcast_arrays(a, b)
    a, b = a.copy(), b.copy()
    if kind == "uniform" and np.any(a > b):
        raise SpecError(f"{where}: uniform lower bound {a.tolist()} exceeds the upper bound {b.tolist()}")
    if kind == "normal" and np.any(b < 0):
        raise SpecError(f"{where}: normal std {b.tolist()} must be >= 0")
    return Distribution(kind, a, b, independent=independent)


def _numbers(value: Any, where: str) -> np.ndarray:
    items = value if isinstance(value, list) else [value]
    if not items or any(isinstance(v, bool) or not isinstance(v, (int, float)) for v in items):
        raise SpecError(f"{where} = {value!r} must be a number or a list of numbers")
    array = np.asarray(items, dtype=np.float64)
    if not np.all(np.isfinite(array)):
        raise SpecError(f"{where} = {value!r} must be finite")
    return array if isinstance(value, list) else array.reshape(())


def _check_support(spec: Spec, target: Target, prefix: str) -> None:
    """Refuse a distribution whose bounds or grid points the schema refuses."""
    d = target.distribution
    if d.kind == "grid":
        extremes = [list(p) if isinstance(p, tuple) else [p] * target.width for p in d.points]
    elif d.kind == "uniform":
        extremes = [np.broadcast_to(x, (target.width,)).tolist() for x in (d.a, d.b)]
    else:
        return  # unbounded: each run is checked before any runs (check_runs)
    where = f"{prefix}: '{'scale: ' if target.mode == 'scale' else ''}{target.key}'"
    for extreme in extremes:
        values = _copy(spec.base)
        try:
            scale = _apply(values, target, extreme)
            if scale is not None:
                _scaled_config(values, scale)
            else:
                build(values)
        except ParameterError as error:
            raise SpecError(f"{where}: {d.kind} reaches {extreme if len(extreme) > 1 else extreme[0]!r}: {error}") from None
    if target.mode == TRUE_ARM_SCALE:
        _check_true_arm_scale(spec.base, where)


# ---------------------------------------------------------------------------------------- sampling

@dataclass(frozen=True)
class Sample:
    """Run ``index``'s parameters: the schema ``values`` the controller's model is built from,
    the ``true_arm_scale`` s (None: not sampled) and the ``drawn`` numbers by table column."""

    index: int
    values: dict[str, Any]
    true_arm_scale: float | None
    drawn: dict[str, Any]


def sample_run(spec: Spec, seed: int, index: int) -> Sample:
    """Run ``index``'s parameters from ``numpy.random.default_rng([seed, index])``: the targets
    draw in spec order; grids take point ``index mod P`` of their Cartesian product (the last
    grid varies fastest) and draw nothing. Then, unless ``set`` or a target gives it,
    noise.seed (the run's measurement noise, if any) is drawn from the same generator."""
    rng = np.random.default_rng([seed, index])
    positions = _grid_positions(spec, index)
    values = _copy(spec.base)
    drawn: dict[str, Any] = {}
    scale = None
    for number, target in enumerate(spec.targets):
        numbers = _draw(target, rng, positions.get(number))
        drawn.update(zip(target.columns, numbers if target.width > 1 else [numbers[0]]))
        applied = _apply(values, target, numbers)
        scale = applied if applied is not None else scale
    if NOISE_SEED not in (spec.document.get("set") or {}) and all(t.parameter != NOISE_SEED for t in spec.targets):
        values[NOISE_SEED] = int(rng.integers(int(PARAMETERS[NOISE_SEED].check.high), endpoint=True))
    return Sample(index, values, scale, drawn)


def _grid_positions(spec: Spec, index: int) -> dict[int, int]:
    """{target number: grid point} of run ``index``."""
    point = index % spec.grid_points
    positions: dict[int, int] = {}
    for number in reversed(range(len(spec.targets))):
        target = spec.targets[number]
        if target.distribution.kind == "grid":
            point, positions[number] = divmod(point, len(target.distribution.points))
    return positions


def _draw(target: Target, rng: np.random.Generator, grid_position: int | None) -> list:
    d = target.distribution
    if d.kind == "grid":
        point = d.points[grid_position]
        return list(point) if isinstance(point, tuple) else [point] * target.width
    size = d.a.shape if d.a.ndim else ((target.width,) if d.independent else None)
    draw = rng.uniform(d.a, d.b, size) if d.kind == "uniform" else rng.normal(d.a, d.b, size)
    return np.broadcast_to(draw, (target.width,)).tolist()


def _copy(values: Mapping[str, Any]) -> dict[str, Any]:
    return {k: list(v) if isinstance(v, list) else v for k, v in values.items()}


def _apply(values: dict[str, Any], target: Target, numbers: Sequence) -> float | None:
    """Write a target's draw into ``values``; return the true-arm scale for that target, else None."""
    if target.mode == TRUE_ARM_SCALE:
        return float(numbers[0])
    current = values[target.parameter]
    if target.index is not None:
        number = numbers[0] * current[target.index] if target.mode == "scale" else numbers[0]
        current[target.index] = number
    elif isinstance(current, list):
        numbers = list(numbers) * len(current) if len(numbers) == 1 else list(numbers)
        values[target.parameter] = [x * c for x, c in zip(numbers, current)] if target.mode == "scale" else numbers
    else:
        values[target.parameter] = numbers[0] * current if target.mode == "scale" else numbers[0]
    return None


def run_config(sample: Sample) -> SystemConfig:
    """The SystemConfig of a sampled run (raises ParameterError outside the schema's ranges)."""
    if sample.true_arm_scale is None or sample.true_arm_scale == 1.0:
        return build(sample.values)
    return _scaled_config(sample.values, sample.true_arm_scale)


def _scaled_config(values: Mapping[str, Any], scale: float) -> SystemConfig:
    """The true arm's masses and inertias times ``scale``; the nominal M0, C0, G0 of eq 17 those
    of the unscaled arm. M, C, G are linear in the masses and inertias, so M(s p) = s M(p) and
    M0 = (1 - u) M(p) = (1 - u') M(s p) with u' = 1 - (1 - u) / s (likewise C, G). u' < 0 (a
    nominal above the true arm, s < 1 - u) is outside the schema's [0, 1) for uncertainty.*, so
    it is set on the built model; the kernels need only 1 - u' > 0, which holds for every s > 0.
    """
    nominal = build(values)
    if not scale > 0:
        raise ParameterError(f"true_arm_scale = {scale!r} must be > 0")
    true_values = _copy(nominal.values)
    for name in TRUE_ARM_PARAMETERS:  # > 0 times valid values: valid, and only the arm changes
        true_values[name] = [scale * x for x in true_values[name]]
    uncertainty = 1.0 - (1.0 - nominal.model.uncertainty) / scale
    names = ("uncertainty.inertia", "uncertainty.coriolis", "uncertainty.gravity")
    true_values.update({name: float(u) for name, u in zip(names, uncertainty)})
    return dataclasses.replace(nominal, values=true_values, model=arm_model(true_values)._replace(uncertainty=uncertainty))


def _check_true_arm_scale(base: dict[str, Any], where: str, scale: float = 1.25) -> None:
    """Refuse true_arm_scale for a model whose M, C, G do not scale with arm.masses, arm.inertias,
    or whose nominal arm is given on its own (nominal.*)."""
    if base.get("model") == URDF_MODEL:
        raise SpecError(f"{where}: true_arm_scale acts on model 'two_link' ({' and '.join(TRUE_ARM_PARAMETERS)}); "
                        "for a URDF arm scale urdf.mass_scale with 'scale:' instead")
    given = [name for name in NOMINAL_ARM if base.get(name)]
    if given:
        raise SpecError(f"{where}: {' and '.join(given)} fix the nominal model already; sample or scale "
                        f"{' and '.join(TRUE_ARM_PARAMETERS)} instead of true_arm_scale")
    unscaled, scaled = build(base), _scaled_config(base, scale)
    q = unscaled.initial_position + 0.3
    dq = np.full(q.shape, 0.7)
    true_ok = all(np.allclose(s, scale * u) for s, u in zip(manipulator_terms(scaled.model, q, dq),
                                                            manipulator_terms(unscaled.model, q, dq)))
    nominal_ok = all(np.allclose(s, u) for s, u in zip(nominal_terms(scaled.model, q, dq),
                                                       nominal_terms(unscaled.model, q, dq)))
    if not (true_ok and nominal_ok):
        raise SpecError(f"{where}: model '{base['model']}' does not scale its M, C, G with "
                        f"{' and '.join(TRUE_ARM_PARAMETERS)}; scale them with 'scale:' instead")


def check_runs(spec: Spec, seed: int, runs: int) -> bool:
    """Build every run's configuration before running any (normal draws are unbounded); return
    whether every run is a compiled loop (``SystemConfig.compiled``)."""
    compiled = True
    for index in range(runs):
        try:
            compiled = run_config(sample_run(spec, seed, index)).compiled and compiled
        except ParameterError as error:
            raise SpecError(f"run {index} of seed {seed}: {error} (narrow the distribution in {spec.source})") from None
    return compiled


# ------------------------------------------------------------------------------------------ running

def outcome_columns(joint_names: Sequence[str]) -> tuple[str, ...]:
    """The columns every row has after run, seed and the sampled parameters."""
    per_joint = ("settling_time_s", *METRIC_NAMES, "max_abs_applied_torque", "final_abs_error_rad")
    return ("failed", "diverged", "diverged_time_s", "settling_time_s",
            *(f"{name}[{joint}]" for name in per_joint for joint in joint_names))


def is_failure(settling_time_s: float, diverged: bool, settle_within: float) -> bool:
    """Failed: diverged, never settled (NaN), or settled later than ``settle_within``."""
    return bool(diverged or not settling_time_s <= settle_within)


def run_row(spec: Spec, seed: int, index: int) -> dict[str, Any]:
    """Run ``index``: its sampled parameters and outcome as one table row. The outcome is
    :func:`fts_control.analysis.summary.simulate_outcome`'s, equal to what ``run_summary`` reads from
    the trace of ``simulate`` (tested), without recording the trace."""
    sample = sample_run(spec, seed, index)
    config = run_config(sample)
    outcome = simulate_outcome(config)
    joints = config.joint_names
    nan = [math.nan] * len(joints)
    settle = [math.nan if t is None else t for t in outcome.settling_time_s or nan]
    per_joint: dict[str, list[float]] = {"settling_time_s": settle}
    for name in METRIC_NAMES:
        per_joint[name] = outcome.metrics[name] if outcome.metrics else nan
    per_joint["max_abs_applied_torque"] = outcome.max_abs_applied_torque or nan
    per_joint["final_abs_error_rad"] = outcome.final_abs_error_rad or nan
    settling = max(settle)  # NaN if any joint never settled
    settling = math.nan if any(math.isnan(t) for t in settle) else settling
    row: dict[str, Any] = {"run": index, "seed": seed, **sample.drawn}
    row.update(failed=is_failure(settling, outcome.diverged, spec.settle_within), diverged=outcome.diverged,
               diverged_time_s=outcome.diverged_step * config.control_period if outcome.diverged else math.nan,
               settling_time_s=settling)
    for name, values in per_joint.items():
        row.update({f"{name}[{joint}]": float(v) for joint, v in zip(joints, values)})
    return row


def run_chunk(spec: Spec, seed: int, indices: Sequence[int]) -> list[dict[str, Any]]:
    """The pure task of both backends: the rows of runs ``indices``."""
    return [run_row(spec, seed, index) for index in indices]


def chunks(runs: int, chunk_size: int) -> list[tuple[int, ...]]:
    """Run indices 0..runs-1 in consecutive chunks of ``chunk_size``."""
    return [tuple(range(start, min(start + chunk_size, runs))) for start in range(0, runs, chunk_size)]


def default_chunk_size(runs: int, workers: int) -> int:
    """About eight chunks per worker (progress and load balance), at most 25 runs each."""
    return max(1, min(25, math.ceil(runs / (8 * max(workers, 1)))))


def available_cores() -> int:
    """The cores this process may run on: its CPU affinity where the system has one (Linux), else
    the machine's CPU count."""
    if hasattr(os, "sched_getaffinity"):
        return len(os.sched_getaffinity(0))
    return os.cpu_count() or 1


def warm_up() -> None:
    """Compile (or load from numba's cache) the closed loop once, before workers start."""
    simulate(build({"duration": 0.002}))


Progress = Callable[[int, int], None]


def run_local(spec: Spec, seed: int, runs: int, workers: int = 1, chunk_size: int | None = None,
              progress: Progress | None = None, threads: bool = False) -> list[dict[str, Any]]:
    """All runs in this process (``workers`` = 1), or in ``workers`` threads of this process
    (``threads``: for compiled loops, which release the GIL), or in a pool of ``workers``
    processes (a URDF arm's loop runs in Python)."""
    parts = chunks(runs, chunk_size or default_chunk_size(runs, workers))
    rows: list[dict[str, Any]] = []
    warm_up()
    if workers <= 1:
        for part in parts:
            rows += run_chunk(spec, seed, part)
            if progress:
                progress(len(rows), runs)
        return rows
    if threads:
        return _run_threads(spec, seed, parts, workers, progress)
    pool = get_context("spawn").Pool(workers)
    try:
        for part_rows in pool.imap_unordered(partial(run_chunk, spec, seed), parts):
            rows += part_rows
            if progress:
                progress(len(rows), runs)
    except BaseException:  # Ctrl-C or a failed chunk: stop the workers now, queued chunks unrun
        pool.terminate()
        raise
    finally:
        pool.close()
        pool.join()
    return rows


def _run_threads(spec: Spec, seed: int, parts: list[tuple[int, ...]], workers: int,
                 progress: Progress | None) -> list[dict[str, Any]]:
    """The chunks in ``workers`` threads; on Ctrl-C or a failed chunk the queued chunks are
    dropped and the running ones (at most ``workers``) finish."""
    rows: list[dict[str, Any]] = []
    runs = sum(len(part) for part in parts)
    with ThreadPoolExecutor(workers, thread_name_prefix="fts-montecarlo") as pool:
        futures = [pool.submit(run_chunk, spec, seed, part) for part in parts]
        try:
            for future in as_completed(futures):
                rows += future.result()
                if progress:
                    progress(len(rows), runs)
        except BaseException:
            for future in futures:
                future.cancel()
            raise
    return rows


def run_dask(spec: Spec, seed: int, runs: int, scheduler: str, chunk_size: int | None = None,
             progress: Progress | None = None, connect_timeout: float = 10.0) -> list[dict[str, Any]]:
    """The same chunks on a Dask distributed cluster at ``scheduler`` (its workers must have
    fts_control installed); rows stream back as chunks complete. Tasks are pure, so the
    scheduler re-runs the chunks of a lost worker."""
    from dask.base import tokenize
    from distributed import Client
    from distributed import as_completed as completed

    rows: list[dict[str, Any]] = []
    with Client(scheduler, timeout=connect_timeout) as client:
        workers = max(len(client.scheduler_info().get("workers", {})), 1)
        parts = chunks(runs, chunk_size or default_chunk_size(runs, workers))
        token = tokenize(spec, seed)
        futures = [client.submit(run_chunk, spec, seed, part, pure=True, key=f"fts-montecarlo-{token}-{part[0]}")
                   for part in parts]
        for future in completed(futures):
            rows += future.result()
            future.release()
            if progress:
                progress(len(rows), runs)
    return rows


def run_montecarlo(spec: Spec, seed: int, runs: int, *, workers: int = 1, scheduler: str | None = None,
                   chunk_size: int | None = None, progress: Progress | None = None) -> dict[str, np.ndarray]:
    """Check every run, run them (locally or on ``scheduler``) and return the table."""
    if runs < 1:
        raise SpecError(f"--runs {runs} must be >= 1")
    if seed < 0:
        raise SpecError(f"--seed {seed} must be >= 0")
    compiled = check_runs(spec, seed, runs)
    if scheduler:
        rows = run_dask(spec, seed, runs, scheduler, chunk_size, progress)
    else:
        rows = run_local(spec, seed, runs, workers, chunk_size, progress, threads=compiled)
    return table(rows, spec)


def table(rows: Iterable[Mapping[str, Any]], spec: Spec) -> dict[str, np.ndarray]:
    """Rows as columns (run, seed, sampled parameters in spec order, outcomes), sorted by run."""
    rows = sorted(rows, key=lambda row: row["run"])
    names = ("run", "seed", *spec.parameter_columns, *outcome_columns(spec.joint_names))
    return {name: np.asarray([row[name] for row in rows]) for name in names}


def write_table(columns: Mapping[str, np.ndarray], path: str | Path) -> Path:
    """``columns`` as Parquet (``.parquet``) or CSV (``.csv``), by pyarrow."""
    import pyarrow as pa

    path = Path(path)
    arrow = pa.table({name: pa.array(values) for name, values in columns.items()})
    if path.suffix == ".parquet":
        import pyarrow.parquet as pq

        pq.write_table(arrow, path)
    else:
        import pyarrow.csv as pacsv

        pacsv.write_csv(arrow, path)
    return path


def read_table(path: str | Path) -> dict[str, np.ndarray]:
    """A table written by :func:`write_table`."""
    path = Path(path)
    if path.suffix == ".parquet":
        import pyarrow.parquet as pq

        arrow = pq.read_table(path)
    else:
        import pyarrow.csv as pacsv

        arrow = pacsv.read_csv(path)
    return {name: arrow.column(name).to_numpy(zero_copy_only=False) for name in arrow.column_names}


def tables_equal(left: Mapping[str, np.ndarray], right: Mapping[str, np.ndarray]) -> bool:
    """Same columns in the same order with the same values, NaN equal to NaN."""
    if list(left) != list(right):
        return False
    for name in left:
        a, b = np.asarray(left[name]), np.asarray(right[name])
        if a.dtype.kind == "f" and b.dtype.kind == "f":
            if not np.array_equal(a, b, equal_nan=True):
                return False
        elif not np.array_equal(a, b):
            return False
    return True
