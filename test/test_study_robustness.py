"""The study's robustness section (controllers 1-4 on the same sampled arms, through the Monte
Carlo engine) and the study on a URDF arm (docs/study.md)."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from fts_control.analysis.montecarlo_report import wilson_interval
from fts_control.analysis.robustness import (
    VARIANTS,
    SpecDocument,
    controller_specs,
    outcome,
    plan,
    read_spec,
    run_robustness,
    section,
    torque_limits,
)
from fts_control.analysis.montecarlo import run_montecarlo
from fts_control.analysis.montecarlo_sampling import sample_run
from fts_control.analysis.montecarlo_spec import SpecError, load_spec, parse_spec
from fts_control.analysis.montecarlo_table import tables_equal

pytestmark = pytest.mark.slow  # studies, sweeps or a package build: seconds to minutes each

ROOT = Path(__file__).resolve().parent.parent
SHORT = 1.5  # [s] long enough for controllers 1-3 to settle from [1, 2] rad, so the counts are not all zero


def sampled(table: dict, spec) -> dict:
    return {name: table[name] for name in spec.parameter_columns}


@pytest.fixture(scope="module")
def robustness():
    return run_robustness(plan(read_spec(), seed=5, runs=3, duration=SHORT))


def test_every_controller_meets_the_same_sampled_arms_and_controller_1s_runs_are_the_montecarlo_commands(robustness):
    reference = robustness.tables[1]
    for variant in VARIANTS:
        assert tables_equal(sampled(robustness.tables[variant], robustness.specs[variant]),
                            sampled(reference, robustness.specs[1])), variant
        assert robustness.specs[variant].base["controller.variant"] == variant
    montecarlo = run_montecarlo(load_spec(ROOT / "config" / "montecarlo_masses.yaml").with_overrides(duration=SHORT), 5, 3)
    assert tables_equal(reference, montecarlo)


def test_the_same_seed_gives_the_same_section_on_two_workers_and_another_seed_other_arms(robustness):
    again = run_robustness(plan(read_spec(), seed=5, runs=3, duration=SHORT), workers=2)
    assert all(tables_equal(again.tables[variant], robustness.tables[variant]) for variant in VARIANTS)
    assert section(again) == section(robustness)
    other = run_robustness(plan(read_spec(), seed=6, runs=3, duration=SHORT))
    assert not np.array_equal(other.tables[1]["true_arm_scale"], robustness.tables[1]["true_arm_scale"])


def test_the_section_states_each_controllers_count_as_the_tables_hold_it(robustness):
    text = "\n".join(section(robustness))
    for variant in VARIANTS:
        settled = int(np.sum(~np.asarray(robustness.tables[variant]["failed"], dtype=bool)))
        rate = wilson_interval(settled, 3)
        assert (f"Controller {variant} settled within 1 s in {settled} of 3 runs: {100 * rate.rate:.1f} % "
                f"(95 % Wilson interval [{100 * rate.low:.1f} %, {100 * rate.high:.1f} %])") in text


def test_an_outcome_counts_settled_runs_commands_within_tau_max_and_the_paired_differences():
    spec = controller_specs(read_spec())[1]
    nan = np.nan
    columns = {
        "run": np.arange(5),
        "true_arm_scale": np.full(5, 1.0),
        "tau_max": np.array([200.0, 200.0, 180.0, 200.0, 180.0]),
        "failed": np.array([False, False, True, True, False]),
        "diverged": np.array([False, False, False, True, False]),
        "settling_time_s": np.array([0.7, 0.8, 1.2, nan, 0.9]),
        "max_abs_applied_torque[joint1]": np.array([150.0, 100.0, 50.0, nan, 180.0]),
        "max_abs_applied_torque[joint2]": np.array([200.0, 199.9, 60.0, nan, 180.0]),
    }
    reference = dict(columns, failed=np.array([False, True, False, False, False]))
    result = outcome(2, columns, spec, reference)
    assert (result.settled, result.within_limit, result.both) == (wilson_interval(3, 5), wilson_interval(2, 5),
                                                                  wilson_interval(1, 5))
    assert result.diverged == 1
    settled_by_the_end = [0.7, 0.8, 1.2, 0.9]
    assert result.settling == (float(np.median(settled_by_the_end)), float(np.percentile(settled_by_the_end, 95)), 1.2)
    assert (result.only_this_fails, result.only_reference_fails) == (2, 1)


@pytest.mark.parametrize("target", [
    {"tau_max": {"uniform": [150.0, 250.0]}},
    {"tau_max": {"uniform": [150.0, 250.0], "independent": True}},
    {"tau_max[1]": {"uniform": [150.0, 250.0]}},
    {"scale": {"tau_max": {"uniform": [0.5, 1.5]}}},
    {"tau_max": {"grid": [[100.0, 300.0], 200.0]}},
], ids=["shared", "independent", "element", "scale", "grid"])
def test_each_runs_tau_max_is_read_from_the_table_as_the_engine_drew_it(target):
    spec = parse_spec({"set": {"scenario": 1}, **target}, "test", ROOT)
    draws = [sample_run(spec, 3, index) for index in range(4)]
    columns = {"run": np.arange(4), **{name: np.array([draw.drawn[name] for draw in draws]) for name in spec.parameter_columns}}
    assert np.array_equal(torque_limits(columns, spec), np.array([draw.values["tau_max"] for draw in draws]))


def test_a_spec_that_samples_the_controller_is_refused_naming_it():
    spec = SpecDocument({"controller.variant": {"grid": [1, 2]}}, "grid.yaml", ROOT)
    with pytest.raises(SpecError, match=r"^spec grid.yaml: samples 'controller.variant'; the study runs controllers "
                                        r"1, 2, 3, 4 on the same draws itself, remove it$"):
        controller_specs(spec)


# ----------------------------------------------------------------------------- the command


def study_command(*arguments: str) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-m", "fts_control.cli", "study", *arguments],
                          cwd=ROOT, capture_output=True, text=True, timeout=600)


@pytest.mark.parametrize(("arguments", "message"), [
    (("--duration", "2"), "fts-control study: --duration applies to --params studies; the paper's runs keep "
                          "Section 5's lengths"),
    (("--robustness-runs", "-1"), "fts-control study: --robustness-runs -1 must be >= 0"),
    (("--params", "config/nothing.yaml"), None),
])
def test_a_refused_command_line_exits_2_with_one_line_before_any_run(tmp_path, arguments, message):
    done = study_command("--out", str(tmp_path / "out"), *arguments)
    lines = done.stderr.strip().splitlines()
    assert done.returncode == 2 and len(lines) == 1, done.stderr
    assert lines[0] == message if message else lines[0].startswith("fts-control study: --params config/nothing.yaml: ")
    assert not (tmp_path / "out").exists()


def test_a_spec_with_an_unknown_parameter_is_refused_before_any_run(tmp_path):
    spec = tmp_path / "spec.yaml"
    spec.write_text("set: {scenario: 1}\narm.mass: {uniform: [0.4, 0.6]}\n")
    done = study_command("--out", str(tmp_path / "out"), "--robustness-spec", str(spec))
    assert done.returncode == 2
    assert done.stderr.strip().startswith(f"fts-control study: spec {spec}: 'arm.mass': unknown parameter 'arm.mass'")
    assert not (tmp_path / "out").exists()


def test_the_study_on_the_ur5_compares_controllers_1_to_4_by_joint_name_and_skips_the_papers_claims(tmp_path):
    out = tmp_path / "ur5"
    done = study_command("--out", str(out), "--params", "config/ur5.yaml", "--quick", "--duration", "0.4",
                         "--robustness-runs", "1")
    assert done.returncode == 0, done.stderr
    report = (out / "report.md").read_text()
    assert "**Not judged here: the claims of Section 5.**" in report
    joints = ("shoulder_pan_joint", "shoulder_lift_joint", "elbow_joint", "wrist_1_joint", "wrist_2_joint", "wrist_3_joint")
    assert "| controller | " + " | ".join(f"settling {joint} [s]" for joint in joints) in report
    assert report.count("| 4 (eq 56) |") == 1 + 2 + 1  # the sweep table, the two fractions' tables, robustness
    assert "1 runs of 0.4 s per controller" in report and "`urdf.mass_scale` uniform(0.7, 1.3)" in report
    assert sorted(png.name for png in out.glob("*.png")) == ["arm-error.png", "arm-sweep-settling.png", "arm-torque.png",
                                                             "robustness-settling.png"]
    lines = done.stdout.splitlines()
    assert lines[0] == "config/ur5.yaml: 6 joints; Section 5's claims are for the 2-link benchmark and not judged (report.md says so)"
    assert [line.split(":")[0] for line in lines[1:5]] == [f"controller {variant}" for variant in VARIANTS]
    assert [line[:len("robustness: Controller 1")] for line in lines[5:9]] == [f"robustness: Controller {variant}" for variant in VARIANTS]
    # ε1 = ε2 = 2000: the explicit scheme is refused at every period, the implicit one runs
    assert lines[9].startswith("sampling: ") and report.count("| explicit | regular | refused") == 2


def test_the_arm_figures_have_one_panel_per_joint_labelled_by_its_name(tmp_path, monkeypatch):
    from fts_control.analysis import figures
    from fts_control.analysis.arm_study import Arm, ArmResult
    from fts_control.analysis.study_runs import Run

    names = ("shoulder", "elbow", "wrist")
    time = np.linspace(0.0, 1.0, 11)
    trace = {"time": time, "position": np.ones((11, 3)), "desired_position": np.zeros((11, 3)),
             "applied_torque": np.zeros((11, 3))}
    runs = {(variant, 1.0): Run(f"c{variant}", 1.0, 1.0, False, settling=[0.5, 0.5, 0.5], trace=trace) for variant in VARIANTS}
    result = ArmResult(Arm(Path("arm.yaml"), "urdf", names, (10.0, 20.0, 30.0), 1.0), (1.0,), 1.0, runs, True, 0.0)
    plt = figures._pyplot()
    drawn = []
    monkeypatch.setattr(plt, "close", drawn.append)
    figures.draw_arm_figures(result, tmp_path)
    error, torque, _ = drawn
    for figure, limit_lines in ((error, 0), (torque, 2)):
        assert [axis.get_ylabel() for axis in figure.axes] == list(names)
        assert [len(axis.get_lines()) for axis in figure.axes] == [len(VARIANTS) + limit_lines] * len(names)
    limits = [sorted({line.get_ydata()[0] for line in axis.get_lines() if line.get_color() == "k"}) for axis in torque.axes]
    assert limits == [[-10.0, 10.0], [-20.0, 20.0], [-30.0, 30.0]]
