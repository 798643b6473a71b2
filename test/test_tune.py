"""fts-control tune: the search space and its refusals, the robust score, the same trials for the
same seed (in this process and as a Dask task), a tuned file that the schema and `fts-control
simulate` take unchanged, and with several objectives the Pareto front and the point taken."""

from __future__ import annotations

import json
import socket

import optuna
import pytest

from fts_control.analysis.tuning import STUDY_NAME, StorageSpec, cvar
from fts_control.analysis.tuning_space import SpaceError, default_space, parse_space
from fts_control.cli import main
from fts_control.core.parameters import build, load_parameter_file

BASE = ["--scenario", "1", "--q0", "1", "2", "--duration", "1.5", "--samples", "2", "--validate", "3", "--no-progress"]
SHORT = [*BASE, "--workers", "1"]


def test_cvar_90_is_the_mean_of_the_worst_tenth():
    assert cvar([float(x) for x in range(1, 21)]) == 19.5  # the worst 2 of 20
    assert cvar([3.0, 1.0, 2.0]) == 3.0  # at least one


def test_the_default_space_is_the_controllers_gains_per_joint_around_their_values():
    values = build({}).values
    space = {d.key: d for d in default_space(values)}
    assert set(space) == {f"{name}[{j}]" for name in ("surface.c1", "surface.c2", "reaching.k1", "reaching.k2",
                                                      "reaching.k3", "compensator.k4") for j in (0, 1)} | {
        "observer.epsilon1", "observer.epsilon2"}
    assert space["reaching.k1[0]"].low == 0.5 and space["reaching.k1[0]"].high == 50.0 and space["reaching.k1[0]"].log
    without = {d.key for d in default_space(build({"compensator.enabled": False}).values)}
    assert not any(key.startswith("compensator.") for key in without)


@pytest.mark.parametrize("document, message", [
    ({"reaching.k9": [1, 2]}, "'reaching.k9' is not a numeric schema parameter"),
    ({"reaching.k1": [5, 5]}, "empty range [5, 5]"),
    ({"reaching.k1[4]": [1, 5]}, "reaching.k1 has no element 4"),
    ({"reaching.k1": {"low": -1, "high": 5}}, "leaves the schema's"),
    ({"joint_names": [1, 2]}, "not a number"),
    ({}, "expected a mapping"),
])
def test_a_bad_search_space_is_refused_naming_the_key(document, message):
    with pytest.raises(SpaceError, match=message.replace("[", r"\[").replace("]", r"\]")):
        parse_space(document, "s.yaml", build({}).values)


def test_a_search_space_naming_an_unknown_parameter_exits_2_with_one_line(tmp_path, capsys):
    space = tmp_path / "space.yaml"
    space.write_text("reaching.k9: [1, 2]\n")
    assert main(["tune", *SHORT, "--trials", "2", "--space", str(space), "--out", str(tmp_path / "out")]) == 2
    lines = capsys.readouterr().err.strip().splitlines()
    assert len(lines) == 1 and "reaching.k9" in lines[0]


def test_an_empty_range_exits_2_with_one_line(tmp_path, capsys):
    space = tmp_path / "space.yaml"
    space.write_text("surface.c1: {low: 3, high: 1}\n")
    assert main(["tune", *SHORT, "--trials", "2", "--space", str(space), "--out", str(tmp_path / "out")]) == 2
    lines = capsys.readouterr().err.strip().splitlines()
    assert len(lines) == 1 and "empty range [3, 1]" in lines[0]


def test_a_storage_that_cannot_be_opened_exits_2_with_one_line(tmp_path, capsys):
    storage = f"sqlite:///{tmp_path}/missing/directory/study.db"
    assert main(["tune", *SHORT, "--trials", "2", "--storage", storage, "--out", str(tmp_path / "out")]) == 2
    lines = capsys.readouterr().err.strip().splitlines()
    assert len(lines) == 1 and "cannot be opened" in lines[0] and storage in lines[0]


def test_the_chattering_penalty_starts_at_the_allowed_ratio_of_the_configured_aice():
    from fts_control.analysis.tuning import Problem, RunResult, score

    runs = [RunResult(0.5, 1.0, 0.3, 1.0, {}), RunResult(0.6, 1.0, 0.3, 1.0, {})]
    assert score(Problem((), (), ("settling",), 0.2), runs)[0] == pytest.approx((0.6 * 1.5,))
    assert score(Problem((), (), ("settling",), 0.2, 2.0), runs)[0] == (0.6,)
    failed = RunResult(None, None, None, None, {"settling": 6.0, "iae": 1.0})
    # the worst of 3 is the failed run, times the settled runs' AICE penalty
    assert score(Problem((), (), ("settling",), 0.2), [failed, *runs])[0] == pytest.approx((6.0 * 1.5,))


def test_several_objectives_are_the_measures_themselves_with_no_penalty():
    from fts_control.analysis.tuning import Problem, RunResult, score

    runs = [RunResult(0.5, 1.0, 0.3, 0.8, {}), RunResult(0.6, 2.0, 0.5, 1.0, {})]
    problem = Problem((), (), ("settling", "aice", "peak_torque", "iae"), 0.2)
    values, metrics = score(problem, runs)
    assert values == (0.6, 0.4, 1.0, 2.0) and metrics["failed_runs"] == 0 and "aice_penalty" not in metrics
    failed = RunResult(None, None, None, None, {"settling": 6.0, "iae": 9.0})
    values, metrics = score(problem, [failed, failed])  # no run settled: no AICE, no peak
    assert values == (6.0, float("inf"), float("inf"), 9.0) and metrics["failed_runs"] == 2


def test_zero_trials_exit_2_with_one_line(tmp_path, capsys):
    assert main(["tune", *SHORT, "--trials", "0", "--out", str(tmp_path / "out")]) == 2
    lines = capsys.readouterr().err.strip().splitlines()
    assert lines == ["fts-control: --trials 0 must be at least 1"]


@pytest.mark.parametrize(("document", "message"), [
    (None, "No such file or directory"),
    ("not json", "not the JSON of fts-control limit"),
    ('{"lower_bound_s": 0.2, "tau_max": [200, 200]}', "not the JSON of fts-control limit"),
    ('{"feasible_time_s": -1, "tau_max": [200, 200]}', "feasible_time_s -1 is not a time"),
    ('{"feasible_time_s": 0.4, "tau_max": [100, 100]}', "its tau_max [100, 100] is not this arm's [200.0, 200.0]"),
])
def test_a_limit_file_that_is_not_this_arms_exits_2_with_one_line(tmp_path, capsys, document, message):
    path = tmp_path / "limit.json"
    if document is not None:
        path.write_text(document)
    assert main(["tune", *SHORT, "--trials", "1", "--limit", str(path), "--out", str(tmp_path / "out")]) == 2
    lines = capsys.readouterr().err.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith(f"fts-control: --limit {path}: ") and message in lines[0], lines
    assert not (tmp_path / "out").exists()


def test_a_limit_file_of_this_arm_is_taken_instead_of_solving_it(tmp_path):
    path = tmp_path / "limit.json"
    path.write_text(json.dumps({"feasible_time_s": 0.369, "lower_bound_s": None, "tau_max": [200.0, 200.0]}))
    out = tmp_path / "out"  # no lower bound, as a URDF arm's limit
    assert main(["tune", *SHORT, "--trials", "1", "--limit", str(path), "--out", str(out)]) == 0
    assert json.loads((out / "tune.json").read_text())["limit"] == {"feasible_time_s": 0.369, "lower_bound_s": None}
    assert "feasible minimum time 0.369 s, no lower bound (none for a URDF arm: docs/limit.md)." in (out / "report.md").read_text()


def _trials(directory):
    study = optuna.load_study(study_name=STUDY_NAME, storage=StorageSpec(str(directory / "study.journal")).open())
    return [(t.params, t.value) for t in study.trials]


@pytest.fixture(scope="module")
def tuned_twice(tmp_path_factory):
    directories = [tmp_path_factory.mktemp(f"tune{k}") for k in range(2)]
    statuses = [main(["tune", *SHORT, "--trials", "4", "--seed", "5", "--out", str(d)]) for d in directories]
    return statuses, directories


def test_the_same_seed_gives_the_same_trials_on_one_worker(tuned_twice):
    statuses, directories = tuned_twice
    assert statuses == [0, 0]
    first, second = (_trials(d) for d in directories)
    assert len(first) == 4 and first == second
    assert len({json.dumps(params, sort_keys=True) for params, _ in first}) == 4  # CMA-ES moved


def test_the_tuned_file_round_trips_through_the_schema_and_simulate_takes_it(tuned_twice, tmp_path):
    _, directories = tuned_twice
    document = json.loads((directories[0] / "tune.json").read_text())
    path = directories[0] / "tuned.yaml"
    values = load_parameter_file(path)
    assert build(values).values == values
    for key, gain in document["best"]["gains"].items():
        name, _, index = key.partition("[")
        assert values[name][int(index.rstrip("]"))] == gain if index else values[name] == gain
    assert document["tuned"]["validation"]["runs"] == 3 and document["default"]["validation"]["runs"] == 3
    assert document["limit"]["lower_bound_s"] <= document["limit"]["feasible_time_s"]
    assert {"tuned.yaml", "tune.json", "report.md", "convergence.png"} <= {p.name for p in directories[0].iterdir()}
    assert main(["simulate", "--params", str(path), "--json", str(tmp_path / "run.json")]) == 0


@pytest.mark.parametrize(("objective", "message"), [
    ("settling,chatter", "--objective settling,chatter: unknown objective 'chatter' (one of settling, iae, or two or "
                         "more of settling, iae, aice, peak_torque separated by commas)"),
    ("settling,", "--objective settling,: several objectives need two or more names, got settling alone"),
    ("aice", "--objective aice: aice alone is not a goal (the slowest gains minimize it); pair it with a speed, "
             "e.g. --objective settling,aice"),
    ("settling,aice,settling", "--objective settling,aice,settling: an objective is named twice"),
])
def test_a_bad_objective_exits_2_with_one_line(tmp_path, capsys, objective, message):
    assert main(["tune", *SHORT, "--trials", "2", "--objective", objective, "--out", str(tmp_path / "out")]) == 2
    assert capsys.readouterr().err.strip().splitlines() == [f"fts-control: {message}"]
    assert not (tmp_path / "out").exists()


@pytest.mark.parametrize(("extra", "message"), [
    (["--objective", "settling,aice", "--chattering-ratio", "2"],
     "--chattering-ratio is for one objective; with several, the Pareto front shows the trade"),
    (["--population", "4"], "--population is NSGA-II's, for several objectives (--objective settling,aice)"),
    (["--objective", "settling,aice", "--population", "0"], "--population 0 must be at least 1"),
    (["--objective", "settling,peak_torque", "--tau-max", "inf"],
     "--objective settling,peak_torque: peak_torque is |tau| / tau_max, and tau_max [inf, inf] has no limit on "
     "some joint"),
    (["--scheduler", "tcp://127.0.0.1:8786"],
     "--workers is for local runs; with --scheduler the cluster's workers run the trials"),
])
def test_options_that_do_not_go_together_exit_2_with_one_line(tmp_path, capsys, extra, message):
    assert main(["tune", *SHORT, "--trials", "2", *extra, "--out", str(tmp_path / "out")]) == 2
    assert capsys.readouterr().err.strip().splitlines() == [f"fts-control: {message}"]


def test_a_scheduler_that_cannot_be_reached_exits_2_with_one_line(tmp_path, capsys, monkeypatch):
    from fts_control.analysis import tuning

    monkeypatch.setattr(tuning, "CONNECT_TIMEOUT", 0.5)
    with socket.socket() as probe:  # a port nobody listens on
        probe.bind(("127.0.0.1", 0))
        address = f"tcp://127.0.0.1:{probe.getsockname()[1]}"
    assert main(["tune", *BASE, "--trials", "2", "--scheduler", address, "--out", str(tmp_path / "out")]) == 2
    lines = capsys.readouterr().err.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith(f"fts-control: --scheduler {address}: cannot be reached ("), lines
    assert not (tmp_path / "out").exists()


def test_trials_as_a_dask_task_on_one_worker_are_the_same_trials_in_the_shared_storage(tuned_twice, tmp_path):
    from distributed import LocalCluster

    _, directories = tuned_twice
    storage = tmp_path / "shared.journal"
    with LocalCluster(n_workers=1, threads_per_worker=1, processes=False, dashboard_address=None) as cluster:
        status = main(["tune", *BASE, "--trials", "4", "--seed", "5", "--scheduler", cluster.scheduler_address,
                       "--storage", str(storage), "--limit", str(_limit_file(tmp_path)), "--out", str(tmp_path / "out")])
    assert status == 0
    study = optuna.load_study(study_name=STUDY_NAME, storage=StorageSpec(str(storage)).open())
    assert [(t.params, t.value) for t in study.trials] == _trials(directories[0])
    document = json.loads((tmp_path / "out" / "tune.json").read_text())
    assert document["backend"] == f"Dask {cluster.scheduler_address}" and document["trials"] == 4


def test_a_study_of_other_objectives_is_not_resumed(tuned_twice, tmp_path, capsys):
    _, directories = tuned_twice
    storage = directories[0] / "study.journal"
    assert main(["tune", *SHORT, "--trials", "1", "--objective", "settling,aice", "--storage", str(storage),
                 "--out", str(tmp_path / "out")]) == 2
    assert capsys.readouterr().err.strip().splitlines() == [
        f"fts-control: --storage {storage}: its study tunes --objective settling, not settling,aice "
        "(give another --storage or --out)"]


def test_the_point_taken_is_the_fastest_no_worse_in_the_others_else_the_knee():
    from fts_control.analysis.tuning_pareto import choose, knee

    front = [(0.40, 0.50), (0.45, 0.30), (0.52, 0.22), (0.70, 0.20)]
    objectives = ("settling", "aice")
    assert choose(front, (0.72, 0.25), objectives)[0] == 2  # the fastest with AICE <= 0.25
    assert choose(front, (0.72, 0.50), objectives)[0] == 0
    index, rule = choose(front, (0.72, 0.10), objectives)  # none is as smooth as the configured gains
    assert index == knee(front) == 1 and rule.startswith("the knee")
    # scaled to [0, 1]: (0, 1), (1/6, 1/3), (0.4, 1/15), (1, 0); nearest the origin is the second (0.373 < 0.405)
    assert knee([(1.0, 5.0), (1.0, 2.0)]) == 1  # a column of one value counts nothing


def _limit_file(directory):
    path = directory / "limit.json"
    path.write_text(json.dumps({"feasible_time_s": 0.369, "lower_bound_s": 0.3, "tau_max": [200.0, 200.0]}))
    return path


PARETO = ["--trials", "8", "--objective", "settling,aice", "--population", "4", "--seed", "3"]


@pytest.fixture(scope="module")
def pareto_twice(tmp_path_factory):
    directories = [tmp_path_factory.mktemp(f"pareto{k}") for k in range(2)]
    limit = _limit_file(directories[0])
    statuses = [main(["tune", *SHORT, *PARETO, "--limit", str(limit), "--out", str(d)]) for d in directories]
    return statuses, directories


def test_several_objectives_give_the_same_trials_for_the_same_seed(pareto_twice):
    statuses, directories = pareto_twice
    assert statuses == [0, 0]
    first, second = ([(t.params, t.values) for t in optuna.load_study(
        study_name=STUDY_NAME, storage=StorageSpec(str(d / "study.journal")).open()).trials] for d in directories)
    assert len(first) == 8 and first == second


def test_the_pareto_front_is_the_feasible_trials_none_dominates_and_tuned_yaml_its_chosen_point(pareto_twice):
    from fts_control.analysis.tuning_pareto import choose

    _, directories = pareto_twice
    out = directories[0]
    document = json.loads((out / "tune.json").read_text())
    study = optuna.load_study(study_name=STUDY_NAME, storage=StorageSpec(str(out / "study.journal")).open())
    feasible = [t for t in study.trials if t.values is not None and t.constraints == {"failed_runs": 0.0}]
    assert all(t.constraints["failed_runs"] == t.user_attrs["failed_runs"] for t in study.trials if t.values)

    def dominated(values):
        return any(all(a <= b for a, b in zip(t.values, values)) and list(t.values) != list(values) for t in feasible)

    front = {p["number"]: tuple(p["values"].values()) for p in document["pareto"]}
    assert front and front == {t.number: tuple(t.values) for t in feasible if not dominated(t.values)}
    configured = tuple(document["default"]["value"].values())
    numbers = [p["number"] for p in document["pareto"]]
    index, rule = choose([front[n] for n in numbers], configured, ("settling", "aice"))
    assert document["best"]["number"] == numbers[index] and document["choice"] == rule
    assert document["best"]["gains"] == document["pareto"][index]["gains"]
    values = load_parameter_file(out / "tuned.yaml")
    for key, gain in document["best"]["gains"].items():
        name, _, element = key.partition("[")
        assert values[name][int(element.rstrip("]"))] == gain if element else values[name] == gain
    assert document["tuned"]["validation"]["runs"] == 3
    assert {"pareto.png", "convergence.png"} <= {p.name for p in out.iterdir()}
    report = (out / "report.md").read_text()
    assert f"tuned.yaml is trial {document['best']['number']}: {rule}." in report
    assert "| trial | CVaR 90 % settling time [s] | mean AICE | |" in report and "![Pareto front](pareto.png)" in report


def test_with_no_run_settled_no_trial_is_feasible_and_the_tune_fails(tmp_path, capsys):
    out = tmp_path / "out"  # 0.2 s runs: no gains settle from [1, 2] rad
    status = main(["tune", *SHORT, "--duration", "0.2", "--trials", "3", "--objective", "settling,peak_torque",
                   "--population", "2", "--limit", str(_limit_file(tmp_path)), "--out", str(out)])
    assert status == 1
    assert capsys.readouterr().err.strip().splitlines()[-1] == "fts-control tune: no trial settled every run (see the study)"
    study = optuna.load_study(study_name=STUDY_NAME, storage=StorageSpec(str(out / "study.journal")).open())
    assert [t.constraints for t in study.trials] == [{"failed_runs": 2.0}] * 3


def test_with_no_run_settled_one_objective_fails_with_one_line_and_writes_no_tuned_file(tmp_path, capsys):
    out = tmp_path / "out"  # 0.2 s runs: no gains settle from [1, 2] rad
    status = main(["tune", *SHORT, "--duration", "0.2", "--trials", "3", "--limit", str(_limit_file(tmp_path)),
                   "--out", str(out)])
    assert status == 1
    assert capsys.readouterr().err.strip().splitlines()[-1] == (
        "fts-control tune: no trial settled any of its 2 runs within 0.2 s (nor did the configured gains' 2 of 2); "
        "a longer --duration or another --space may")
    assert not (out / "tuned.yaml").exists()


def test_the_quantiles_of_runs_that_never_settled_are_none_not_nan():
    import numpy as np

    from fts_control.analysis.tuning import settled_quantile

    never = np.array([np.inf, np.inf, np.inf])
    assert settled_quantile(never, 0.5) is None and settled_quantile(never, 0.9) is None
    assert settled_quantile(np.array([0.5, 0.7, np.inf]), 0.5) == 0.7
    assert settled_quantile(np.array([0.5, 0.7, np.inf]), 0.9) is None
    assert settled_quantile(np.array([]), 0.5) is None
