"""`fts-control soak` end to end, shortened to a fraction of a minute: the realtime graph against
mujoco_arm_node, its split recording, the per-minute table and soak.json."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from fts_control.cli import main
from fts_control.recording.bag_layout import recording_files

pytestmark = [pytest.mark.ros, pytest.mark.slow]

NODES = {"controller_node", "mujoco_arm_node", "observer_node", "recorder_node", "trajectory_node"}


def test_a_short_soak_records_a_split_bag_and_reports_its_minute_of_every_node(tmp_path: Path, ros_domain_id, capfd):
    status = main(["soak", "--minutes", "0.2", "--split-minutes", "0.05", "--out", str(tmp_path),
                   "--domain-id", str(ros_domain_id)])
    printed = capfd.readouterr().out
    report = json.loads((tmp_path / "soak.json").read_text())
    # the verdict is the report's: exit 0 exactly when no problem was found (timing on this host decides which)
    assert status == (0 if not report["problems"] else 1), report["problems"]
    assert printed.rstrip().endswith("OK" if status == 0 else f"{len(report['problems'])} problem(s)")
    assert len(recording_files(tmp_path / "soak")) >= 3  # a file per 3 s of a 12 s run, the last one cut short
    assert (tmp_path / "soak" / "metadata.yaml").is_file()
    (minute,) = report["minutes"]
    assert minute["minute"] == 0 and minute["states"] > 0  # how many depends on the host: not asserted
    assert set(minute["rss_mib"]) == NODES and all(mib > 0 for mib in minute["rss_mib"].values())
    assert (report["busy_loops"], report["priority"], report["driver_rate_hz"]) == (0, 0, 1000.0)
    assert "nodes under the default scheduler" in printed
