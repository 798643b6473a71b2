"""`fts-control campaign`: a run's figures and a case's distribution from synthetic runs, and the
command end to end with N = 2 short realtime runs of the 2-link against mujoco_arm_node."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest
from mcap.reader import make_reader

from fts_control.analysis.campaign import CampaignRun, campaign_run, campaign_table, case_summary
from fts_control.cli import main
from fts_control.core.parameters import ParameterError
from fts_control.commands.campaign import parse_case, parse_cases


def run_of(index: int, error: float | None, safe: int = 0, restarts: int = 0, failures=()) -> CampaignRun:
    return CampaignRun("arm@250 quiet", index, error, None if error is None else 2 * error, safe, restarts, 0,
                       1.5 + index, index, 1.0, f"run{index}.mcap", tuple(failures))


def test_a_run_is_judged_outside_the_arm_s_recoveries_with_the_safe_episodes_no_arm_pause_explains():
    graph = {"counters": {"observer_node": {"observer_restarts": 2, "observer_projections": 7}},
             "latency_ms": {"p99": 1.25}, "failures": []}
    judged = {"safe_episodes": 3, "safe_episodes_after_arm_pauses": 1, "arm_pauses": 4, "commands_per_state": 0.999,
              "error_max_rad": [0.001, 0.015], "error_max_with_recoveries_rad": [0.3, 0.015]}
    run = campaign_run("arm@250 quiet", 0, graph, judged, "run00.mcap")
    assert run == CampaignRun("arm@250 quiet", 0, 0.015, 0.3, 2, 2, 7, 1.25, 4, 0.999, "run00.mcap", ())
    assert not run.holds()  # two safe episodes while the arm ran
    held = campaign_run("arm@250 quiet", 1, graph, judged | {"safe_episodes": 1}, "run01.mcap")
    assert held.safe_episodes == 0 and held.holds() and not held.holds(band=0.01)
    died = campaign_run("arm@250 quiet", 2, graph | {"failures": ["observer_node exited with status 1"]},
                        judged | {"safe_episodes": 1}, "run02.mcap")
    assert not died.holds()


def test_a_case_gives_its_worst_and_p90_runs_and_a_failed_run_counts_as_lost():
    runs = [run_of(index, 0.001 * (index + 1)) for index in range(9)] + [run_of(9, None, failures=["a node died"])]
    summary = case_summary(runs)
    assert (summary["runs"], summary["held"], summary["worst_run"]) == (10, 9, 9)
    assert summary["error_max_worst_rad"] == np.inf and summary["error_max_p90_rad"] == np.inf
    summary = case_summary(runs[:9])
    assert summary["error_max_p90_rad"] == pytest.approx(0.009) and summary["error_max_worst_rad"] == pytest.approx(0.009)
    assert summary["error_max_with_recoveries_worst_rad"] == pytest.approx(0.018)
    assert (summary["arm_pauses"], summary["latency_p99_ms_max"], summary["failures"]) == (36, 9.5, [])
    table = campaign_table({"arm@250 quiet": runs[:9]}).splitlines()
    assert table[0].startswith(r"| case | held (\|e\| <= 0.02 rad, 0 safe episodes) |")
    assert table[2] == "| arm@250 quiet | 9 of 9 | 0.009 | 0.009 | 0.018 | 0 | 0 | 9.50 | 36 | 0 |"
    assert campaign_table({"arm@250 quiet": runs}).splitlines()[2].endswith(" | 1 |")  # the run whose node died


@pytest.mark.parametrize("text", ["config/panda.yaml", "config/panda.yaml@", "@250", "config/panda.yaml@50",
                                  "config/panda.yaml@fast"])
def test_a_malformed_case_is_refused(text):
    with pytest.raises(ParameterError, match="expected FILE@HZ with a driver rate of 100-1000 Hz"):
        parse_case(text)


def test_a_case_names_its_file_and_rate():
    assert parse_case("config/panda.yaml@250")[::2] == ("panda@250", 250.0)
    name, file, rate = parse_case("scenario1@1000")
    assert (name, rate) == ("scenario1@1000", 1000.0) and Path(file).name == "scenario1.yaml"


def test_two_files_of_one_name_are_told_apart_by_their_paths_and_a_case_given_twice_is_refused():
    cases = parse_cases(["a/tuned.yaml@500", "b/tuned.yaml@500", "config/panda.yaml@250", "b/tuned.yaml@250"])
    assert [name for name, _, _ in cases] == ["a/tuned.yaml@500", "b/tuned.yaml@500", "panda@250", "tuned@250"]
    with pytest.raises(ParameterError, match="--case config/panda.yaml@250 given more than once"):
        parse_cases(["config/panda.yaml@250", "config/panda.yaml@250"])


@pytest.mark.ros
@pytest.mark.slow
def test_two_short_realtime_runs_of_the_2_link_give_a_table_the_json_and_the_worst_recording(tmp_path: Path, ros_domain_id):
    status = main(["campaign", "--case", "scenario1@1000", "--runs", "2", "--duration", "3", "--settled-after", "1.5",
                   "--out", str(tmp_path), "--domain-id", str(ros_domain_id)])
    report = json.loads((tmp_path / "campaign.json").read_text())
    (case,) = report["cases"].values()
    runs = case["runs"]
    assert [run["index"] for run in runs] == [0, 1]
    # the verdict is the runs': exit 0 exactly when both held (the host's timing decides which)
    assert status == (0 if case["summary"]["held"] == 2 else 1)
    for run in runs:  # judged unless the arm paused so often that every state lies in a recovery from a pause
        assert run["failures"] or (run["latency_p99_ms"] > 0.0 and run["error_max_with_recoveries_rad"] is not None
                                   and (run["error_max_rad"] is not None or run["arm_pauses"] > 0))
    directory = tmp_path / "scenario1_1000_quiet"
    assert sorted(path.name for path in directory.glob("*.mcap")) == ["worst.mcap"]  # the others removed
    with open(directory / "worst.mcap", "rb") as stream:
        topics = {channel.topic for channel in make_reader(stream).get_summary().channels.values()}
    assert {"/joint_states", "/effort_controller/commands"} <= topics
    table = (tmp_path / "campaign.md").read_text().splitlines()
    assert table[2].startswith(f"| scenario1@1000 quiet | {case['summary']['held']} of 2 | ")
