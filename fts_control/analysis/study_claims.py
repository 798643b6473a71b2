"""The Section 5 study's claims and how they are judged.

Each statement of the paper is a :class:`Claim`: its wording, the paper's number(s) in it
(``figure``, written once and formatted into the wording), and the :class:`Check` s it is judged
on (a measured :class:`Quantity` of some runs against a limit: the paper's number, the run's
tau_max or fixed-time bound, or the same quantity of another run). :func:`evaluate_claims` is the
one loop that turns them into :class:`Verdict` s from the measured values. The chattering
option's targets are claims of the same kind. A diverged run (``trace.diverged``) is judged as
diverged, never by numbers.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Iterable, Sequence
from dataclasses import dataclass
from functools import partial
from string import Formatter

from .study_cases import DEFAULT_TAU_MAX, LONG_DURATION, study_cases
from .study_runs import ESTIMATE_SKIP, Run, StudyResult

SETTLING_TOLERANCE = 0.1  # [s] a settling time read from the paper holds if measured <= it + this
PERCENT_TOLERANCE = 1.0  # [percentage points] a printed reduction holds if measured >= it - this

# ----------------------------------------------------------------------------- what is measured

Values = tuple[float, ...]  # one value per joint, or a single value for the whole arm


@dataclass(frozen=True)
class Quantity:
    """A measured quantity of a run: ``of`` maps a run that did not diverge to its values.

    ``settling``: a settling time, inf where the run did not settle by its end. A diverged run
    never settles (inf); any other quantity of it is not measured (None).
    """

    name: str
    unit: str
    of: Callable[[Run], Sequence[float]]
    settling: bool = False

    def value(self, run: Run) -> Values | None:
        if run.diverged:
            return (math.inf,) if self.settling else None
        return tuple(float(value) for value in self.of(run))

    def format(self, values: Values | None, run: Run) -> str:
        if run.diverged:
            return f"diverged at {run.diverged_time:.3f} s"
        if self.settling:
            text = "/".join("not settled" if math.isinf(value) else f"{value:.3f}" for value in values)
            return text + (" s" if all(math.isfinite(value) for value in values) else f" (in {run.duration:g} s)")
        text = f"{values[0]:.4g}" if len(values) == 1 else vector_text(values)
        return f"{text} {self.unit}".rstrip()


def _settling_times(times: Iterable[float | None]) -> list[float]:
    return [math.inf if time is None else time for time in times]


SETTLING = Quantity("settling time", "s", lambda run: _settling_times(run.settling), settling=True)
SLOWER_SETTLING = Quantity("settling time of the slower joint", "s",
                           lambda run: [max(_settling_times(run.settling))], settling=True)
VELOCITY_SETTLING = Quantity("velocity error settling time", "s",
                             lambda run: _settling_times(run.velocity_settling), settling=True)
TOTAL_IAE = Quantity("IAE of both joints", "", lambda run: [sum(run.metrics["IAE"])])
TOTAL_AAE = Quantity("AAE of both joints", "", lambda run: [sum(run.metrics["AAE"])])
ECI = Quantity("ECI", "N m", lambda run: run.metrics["ECI"])
AECI = Quantity("AECI", "N m", lambda run: run.metrics["AECI"])
AICE = Quantity("AICE", "N m", lambda run: run.metrics["AICE"])
PEAK_COMMAND = Quantity("peak unsaturated command", "N m", lambda run: [max(run.peak_command)])
STEADY_ERROR = Quantity("steady error", "rad", lambda run: [max(run.steady_error)])
LATE_ESTIMATE_ERROR = Quantity(f"RMS(d_hat - d) for t >= {ESTIMATE_SKIP:g} s", "rad/s^2",
                               lambda run: run.estimate_rms)
EARLY_ESTIMATE_ERROR = Quantity(f"RMS(d_hat - d) for t < {ESTIMATE_SKIP:g} s", "rad/s^2",
                                lambda run: run.estimate_rms_start)


# ----------------------------------------------------------------------------- what it is held against


@dataclass(frozen=True)
class Bound:
    """The most a subject's value may be (per joint, or one for all) and how the report names it.

    ``strict``: the value must be below the bound, not merely at most it.
    """

    values: Values | None  # None: not measured (the reference run diverged)
    text: str
    strict: bool = False


Lookup = Callable[[str], Run]  # case key -> the run judged at this tau_max and horizon


@dataclass(frozen=True)
class Figure:
    """At most the claim's number(s), plus ``tolerance``; ``strict``: below."""

    tolerance: float = 0.0
    strict: bool = False

    def bound(self, quantity: Quantity, run: Run, lookup: Lookup, figure: Values) -> Bound | None:
        text = " / ".join(f"{value:g}" for value in figure) + (f" + {self.tolerance:g}" if self.tolerance else "")
        return Bound(tuple(value + self.tolerance for value in figure), f"{text} {quantity.unit}".rstrip(), self.strict)


@dataclass(frozen=True)
class Reference:
    """At most the same quantity of the run of case ``key``; ``strict``: below."""

    key: str
    strict: bool = False

    def bound(self, quantity: Quantity, run: Run, lookup: Lookup, figure: Values) -> Bound | None:
        reference = lookup(self.key)
        values = quantity.value(reference)
        return Bound(values, f"{self.key} {quantity.format(values, reference)}", self.strict)


@dataclass(frozen=True)
class Cut:
    """Lower than the run of case ``key`` by at least the claim's percentage(s), less ``tolerance``."""

    key: str
    tolerance: float = 0.0

    def bound(self, quantity: Quantity, run: Run, lookup: Lookup, figure: Values) -> Bound | None:
        reference = lookup(self.key)
        reference_values = quantity.value(reference)
        text = f"{self.key} {quantity.format(reference_values, reference)}"
        if reference_values is None:
            return Bound(None, text)
        needed = tuple(percent - self.tolerance for percent in figure)
        measured = quantity.value(run)
        if measured is not None:
            text += ": cut " + " / ".join(f"{reduction_percent(value, limit):.1f} %"
                                          for value, limit in _joints(measured, reference_values))
        text += ", needed " + " / ".join(f"{percent:g} %" for percent in needed)
        return Bound(tuple(value * (1.0 - percent / 100.0) for value, percent in _joints(reference_values, needed)), text)


@dataclass(frozen=True)
class Within:
    """At most the claim's percentage above the same quantity of the run of case ``key``."""

    key: str

    def bound(self, quantity: Quantity, run: Run, lookup: Lookup, figure: Values) -> Bound | None:
        reference = lookup(self.key)
        values = quantity.value(reference)
        text = f"{self.key} {quantity.format(values, reference)} + {figure[0]:g} %"
        return Bound(None if values is None else tuple(value * (1.0 + figure[0] / 100.0) for value in values), text)


@dataclass(frozen=True)
class TorqueLimit:
    """At most the run's torque limit tau_max."""

    def bound(self, quantity: Quantity, run: Run, lookup: Lookup, figure: Values) -> Bound | None:
        return Bound((run.tau_max,), f"tau_max {tau_text(run.tau_max)}")


@dataclass(frozen=True)
class FixedTimeBound:
    """At most Theorem 3's T plus the band time; None (not judged) where the controller has no finite T."""

    def bound(self, quantity: Quantity, run: Run, lookup: Lookup, figure: Values) -> Bound | None:
        if not math.isfinite(run.bound_to_band):
            return None
        return Bound((run.bound_to_band,), f"T + band time {run.bound_to_band:.3g} s")


# A limit's ``bound(quantity, run, lookup, figure)`` is the Bound of one subject run, or None
# where the limit does not cover that run.
Limit = Figure | Reference | Cut | Within | TorqueLimit | FixedTimeBound


def _joints(values: Values, bounds: Values) -> list[tuple[float, float]]:
    """Pairs joint by joint; a single value stands for every joint."""
    count = max(len(values), len(bounds))
    return [(values[0 if len(values) == 1 else joint], bounds[0 if len(bounds) == 1 else joint]) for joint in range(count)]


def reduction_percent(value: float, reference: float) -> float:
    """How much lower ``value`` is than ``reference`` [%] (NaN without a positive reference)."""
    return 100.0 * (1.0 - value / reference) if reference > 0 else math.nan


def judge(quantity: Quantity, values: Values | None, bound: Bound, horizon: float) -> bool | None:
    """Whether every value is at most its bound (below it if ``bound.strict``); None when undecided.

    Undecided: a value or the bound is not measured, or a run that did not settle stopped
    (at ``horizon`` seconds) before the time bound it is held against.
    """
    if values is None or bound.values is None:
        return None
    outcomes: list[bool | None] = []
    for value, limit in _joints(values, bound.values):
        if quantity.settling and math.isinf(value):
            outcomes.append(False if horizon >= limit else None)
        else:
            outcomes.append(value < limit if bound.strict else value <= limit)
    return all_hold(outcomes)


def all_hold(outcomes: Iterable[bool | None]) -> bool | None:
    """False if any outcome is False, else None if any is None (or there is none), else True."""
    outcomes = list(outcomes)
    if False in outcomes:
        return False
    if None in outcomes or not outcomes:
        return None
    return True


# ----------------------------------------------------------------------------- claims


@dataclass(frozen=True)
class Check:
    """``quantity`` of each case in ``subjects`` against ``limit``.

    ``longest``: judge the LONG_DURATION runs where the study has them (Theorem 3's bound can be
    longer than the paper's 10 s).
    """

    quantity: Quantity
    subjects: tuple[str, ...]
    limit: Limit
    longest: bool = False


@dataclass(frozen=True)
class Claim:
    """A statement of the paper and the checks it is judged on.

    ``statement`` has one ``{}`` placeholder per number in ``figure`` (the paper's numbers, or
    this study's reading of a word such as "significantly"); :attr:`text` fills them in.
    """

    key: str
    statement: str
    source: str
    checks: tuple[Check, ...]
    figure: Values = ()

    def __post_init__(self) -> None:
        placeholders = sum(1 for _, name, _, _ in Formatter().parse(self.statement) if name is not None)
        if placeholders != len(self.figure):
            raise ValueError(f"claim {self.key!r}: the statement has {placeholders} placeholder(s) "
                             f"for {len(self.figure)} number(s) in figure={self.figure}")

    @property
    def text(self) -> str:
        return self.statement.format(*self.figure)

    @property
    def case_keys(self) -> set[str]:
        """Every case the claim reads: the checks' subjects and their reference runs."""
        subjects = {key for check in self.checks for key in check.subjects}
        references = {getattr(check.limit, "key", None) for check in self.checks}
        return subjects | (references - {None})


VERDICT_WORDS = {True: "holds", False: "does not hold", None: "undecided"}


@dataclass(frozen=True)
class Verdict:
    """A claim judged at one torque limit: what was measured and whether the claim holds."""

    claim: Claim
    tau_max: float
    measured: str
    holds: bool | None  # None: undecided (a run diverged, or stopped before a time bound)

    @property
    def word(self) -> str:
        return VERDICT_WORDS[self.holds]


def _versus(subjects: tuple[str, ...], reference: str) -> tuple[Check, ...]:
    """Settling time and IAE of ``subjects`` at most those of ``reference``."""
    return tuple(Check(quantity, subjects, Reference(reference)) for quantity in (SLOWER_SETTLING, TOTAL_IAE))


def _lower_by(subject: str, references: tuple[str, ...]) -> tuple[Check, ...]:
    """IAE and AAE of ``subject`` lower than each reference's by at least the claim's percentage."""
    return tuple(Check(quantity, (subject,), Cut(reference)) for reference in references for quantity in (TOTAL_IAE, TOTAL_AAE))


PAPER_SCHEME_CASES = tuple(case.key for case in study_cases() if not case.beyond_paper)

PAPER_CLAIMS: tuple[Claim, ...] = (
    Claim("settle-c12", "From [1, 2] rad controllers 1 and 2 track within {:g} s", "Sec. 5, Fig. 3a/4a",
          (Check(SETTLING, ("s1-q12-c1", "s1-q12-c2"), Figure(SETTLING_TOLERANCE)),), figure=(0.4,)),
    Claim("settle-c3", "From [1, 2] rad controller 3 tracks within {:g} s", "Sec. 5, Fig. 3a/4a",
          (Check(SETTLING, ("s1-q12-c3",), Figure(SETTLING_TOLERANCE)),), figure=(0.7,)),
    Claim("better-than-c3", "Controllers 1 and 2 are better than 3 from any initial position (settling time and IAE)",
          "Sec. 5, Fig. 3-6, 9-12",
          _versus(("s1-q12-c1", "s1-q12-c2"), "s1-q12-c3") + _versus(("s1-q80-c1", "s1-q80-c2"), "s1-q80-c3")),
    Claim("iae-c1", "Controller 1's IAE and AAE are significantly (read: >= {:g} %) lower than controllers 2's and 3's",
          "Sec. 5, Fig. 9-12",
          _lower_by("s1-q12-c1", ("s1-q12-c2", "s1-q12-c3")) + _lower_by("s1-q80-c1", ("s1-q80-c2", "s1-q80-c3")),
          figure=(10.0,)),
    Claim("torque-within", "The initial torques of controllers 1 and 2 are within what the actuator can bear "
          "(peak unsaturated command <= tau_max)", "Sec. 5, Fig. 7",
          (Check(PEAK_COMMAND, ("s1-q12-c1", "s1-q12-c2", "s1-q80-c1", "s1-q80-c2"), TorqueLimit()),)),
    Claim("observer", "Controller 1's observer estimates the lumped disturbance more accurately and faster "
          "than controller 3's (from [1, 2] rad)", "Sec. 5, Fig. 8",
          (Check(LATE_ESTIMATE_ERROR, ("s1-q12-c1",), Reference("s1-q12-c3", strict=True)),
           Check(EARLY_ESTIMATE_ERROR, ("s1-q12-c1",), Reference("s1-q12-c3", strict=True)))),
    Claim("s2-1s", "Scenario 2: controller 1's position error converges within {:g} s", "Sec. 5, Fig. 24",
          (Check(SETTLING, ("s2-c1",), Figure(SETTLING_TOLERANCE)),), figure=(1.0,)),
    Claim("s2-1s-velocity", "Scenario 2: controller 1's velocity error converges within {:g} s (band 0.01 rad/s)",
          "Sec. 5, Fig. 25", (Check(VELOCITY_SETTLING, ("s2-c1",), Figure(SETTLING_TOLERANCE)),), figure=(1.0,)),
    Claim("s2-vs-c4", "Scenario 2: controller 1 converges faster than controller 4", "Sec. 5, Fig. 22-25",
          (Check(SLOWER_SETTLING, ("s2-c1",), Reference("s2-c4", strict=True)),)),
    Claim("aice", "The FTSC reduces AICE by {:g} % (joint 1) and {:g} % (joint 2) (controller 1 vs 2)",
          "Sec. 5, Fig. 21", (Check(AICE, ("s2-c1",), Cut("s2-c2", PERCENT_TOLERANCE)),), figure=(88.219, 52.9)),
    Claim("eci", "The FTSC reduces the control input (ECI, AECI; controller 1 vs 2)", "Sec. 5, Fig. 19-20",
          (Check(ECI, ("s2-c1",), Reference("s2-c2", strict=True)),
           Check(AECI, ("s2-c1",), Reference("s2-c2", strict=True)))),
    Claim("theorem3", "Theorem 3: the error settles within T <= T_DO + T_a + T_r + T_s (+ band time) from any "
          "initial state", "Sec. 4, Theorem 3",
          (Check(SLOWER_SETTLING, PAPER_SCHEME_CASES, FixedTimeBound(), longest=True),)),
)

CHATTERING_TARGETS: tuple[Claim, ...] = (
    Claim("chattering-aice", "AICE cut against controller 2 >= {:g} % (joint 1) and >= {:g} % (joint 2)",
          "chattering option", (Check(AICE, ("s2-c1-chat",), Cut("s2-c2")),), figure=(88.0, 53.0)),
    Claim("chattering-settling", "settling within {:g} % of controller 1's", "chattering option",
          (Check(SETTLING, ("s2-c1-chat",), Within("s2-c1")),), figure=(10.0,)),
    Claim("chattering-steady", "steady error < {:g} rad", "chattering option",
          (Check(STEADY_ERROR, ("s2-c1-chat",), Figure(strict=True)),), figure=(1e-3,)),
)


def _judged_run(result: StudyResult, tau_max: float, longest: bool, key: str) -> Run:
    return result.longest_run(key, tau_max) if longest else result.run(key, tau_max)


def evaluate_claims(result: StudyResult, tau_max: float = DEFAULT_TAU_MAX,
                    claims: Iterable[Claim] = PAPER_CLAIMS) -> list[Verdict]:
    """Every claim judged on the runs at ``tau_max``: it holds if every check holds on every subject."""
    verdicts = []
    for claim in claims:
        outcomes: list[bool | None] = []
        notes: list[str] = []
        for check in claim.checks:
            lookup = partial(_judged_run, result, tau_max, check.longest)
            parts = []
            for subject in check.subjects:
                run = lookup(subject)
                bound = check.limit.bound(check.quantity, run, lookup, claim.figure)
                if bound is None:  # the limit does not cover this run
                    continue
                values = check.quantity.value(run)
                outcomes.append(judge(check.quantity, values, bound, run.duration))
                parts.append(f"{subject} {check.quantity.format(values, run)} vs {bound.text}")
            horizon = f" (the {LONG_DURATION:g} s run where a case has one)" if check.longest and result.long_runs else ""
            notes.append(f"{check.quantity.name}{horizon}: " + ", ".join(parts))
        verdicts.append(Verdict(claim, tau_max, "; ".join(notes), all_hold(outcomes)))
    return verdicts


# ----------------------------------------------------------------------------- how values read


def vector_text(values: Iterable[float]) -> str:
    """``[v1, v2]``, 4 significant digits."""
    return "[" + ", ".join(f"{value:.4g}" for value in values) + "]"


def tau_text(value: float) -> str:
    """A torque limit as the report writes it."""
    return "no limit" if math.isinf(value) else f"{value:g} N m"
