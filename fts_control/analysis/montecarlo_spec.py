"""The Monte Carlo spec (docs/montecarlo.md): distributions over the parameter schema, parsed and
checked against it before any run; what each target does to the parameters (:meth:`Target.apply`)
and the configuration a true_arm_scale gives (:func:`scaled_config`). No ROS, no runs."""

from __future__ import annotations

import dataclasses
import difflib
import math
import re
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Mapping, Sequence

import numpy as np
import yaml

from ..config_files import scenario_file
from ..core.models import manipulator_terms, nominal_terms
from ..core.parameters import (
    NOMINAL_ARM, PARAMETERS, URDF_MODEL, ParameterError, SystemConfig, arm_model, build, load_parameter_file,
    validate,
)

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

    def apply(self, values: dict[str, Any], numbers: Sequence) -> float | None:
        """Write this target's draw ``numbers`` into ``values``; return the true-arm scale for
        a true_arm_scale target, else None."""
        if self.mode == TRUE_ARM_SCALE:
            return float(numbers[0])
        current = values[self.parameter]
        if self.index is not None:
            number = numbers[0] * current[self.index] if self.mode == "scale" else numbers[0]
            current[self.index] = number
        elif isinstance(current, list):
            numbers = list(numbers) * len(current) if len(numbers) == 1 else list(numbers)
            values[self.parameter] = [x * c for x, c in zip(numbers, current)] if self.mode == "scale" else numbers
        else:
            values[self.parameter] = numbers[0] * current if self.mode == "scale" else numbers[0]
        return None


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
        values = copy_values(spec.base)
        try:
            scale = target.apply(values, extreme)
            if scale is not None:
                scaled_config(values, scale)
            else:
                build(values)
        except ParameterError as error:
            raise SpecError(f"{where}: {d.kind} reaches {extreme if len(extreme) > 1 else extreme[0]!r}: {error}") from None
    if target.mode == TRUE_ARM_SCALE:
        _check_true_arm_scale(spec.base, where)


def copy_values(values: Mapping[str, Any]) -> dict[str, Any]:
    """``values`` with its lists copied, so that a draw written into it leaves the original alone."""
    return {k: list(v) if isinstance(v, list) else v for k, v in values.items()}


def scaled_config(values: Mapping[str, Any], scale: float) -> SystemConfig:
    """The true arm's masses and inertias times ``scale``; the nominal M0, C0, G0 of eq 17 those
    of the unscaled arm. M, C, G are linear in the masses and inertias, so M(s p) = s M(p) and
    M0 = (1 - u) M(p) = (1 - u') M(s p) with u' = 1 - (1 - u) / s (likewise C, G). u' < 0 (a
    nominal above the true arm, s < 1 - u) is outside the schema's [0, 1) for uncertainty.*, so
    it is set on the built model; the kernels need only 1 - u' > 0, which holds for every s > 0.
    """
    nominal = build(values)
    if not scale > 0:
        raise ParameterError(f"true_arm_scale = {scale!r} must be > 0")
    true_values = copy_values(nominal.values)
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
    unscaled, scaled = build(base), scaled_config(base, scale)
    q = unscaled.initial_position + 0.3
    dq = np.full(q.shape, 0.7)
    true_ok = all(np.allclose(s, scale * u) for s, u in zip(manipulator_terms(scaled.model, q, dq),
                                                            manipulator_terms(unscaled.model, q, dq)))
    nominal_ok = all(np.allclose(s, u) for s, u in zip(nominal_terms(scaled.model, q, dq),
                                                       nominal_terms(unscaled.model, q, dq)))
    if not (true_ok and nominal_ok):
        raise SpecError(f"{where}: model '{base['model']}' does not scale its M, C, G with "
                        f"{' and '.join(TRUE_ARM_PARAMETERS)}; scale them with 'scale:' instead")
