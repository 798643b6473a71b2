"""The parameter schema: each parameter declared once, its defaults valid; and model 'urdf' is the
only configuration that imports Pinocchio (core/urdf_parameters.py), so a 2-link arm is built and
simulated where Pinocchio cannot be imported."""

from __future__ import annotations

import json
import subprocess
import sys

from fts_control.core.parameters import validate
from fts_control.core.schema import PARAMETERS, SCHEMA, defaults

#: Runs the code of argv[1] with pinocchio refused at import.
WITHOUT_PINOCCHIO = """
import importlib.abc, sys
class RefusePinocchio(importlib.abc.MetaPathFinder):
    def find_spec(self, name, path, target=None):
        if name.partition(".")[0] == "pinocchio":
            raise ImportError(f"{name}: Pinocchio is not importable in this test")
sys.meta_path.insert(0, RefusePinocchio())
exec(sys.argv[1])
"""

SIMULATE_TWO_LINK = """
import json, sys
from fts_control.core.parameters import build
from fts_control.simulation.loop import simulate
trace = simulate(build({"duration": 0.05}))
print(json.dumps({"steps": len(trace.time), "final": trace.position[-1].tolist(),
                  "pinocchio": any(m.partition(".")[0] == "pinocchio" for m in sys.modules)}))
"""

BUILD_URDF = """
from fts_control.config_files import config_directory
from fts_control.core.parameters import build, load_parameter_file
build(load_parameter_file(config_directory() / "ur5.yaml"))
"""


def without_pinocchio(code: str) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-c", WITHOUT_PINOCCHIO, code], capture_output=True, text=True, timeout=300)


def test_every_parameter_is_declared_once():
    assert len(PARAMETERS) == len(SCHEMA)


def test_the_defaults_are_valid_and_validate_to_themselves():
    assert validate({}) == defaults()


def test_a_two_link_arm_is_built_and_simulated_without_pinocchio():
    from fts_control.core.parameters import build
    from fts_control.simulation.loop import simulate

    result = without_pinocchio(SIMULATE_TWO_LINK)
    assert result.returncode == 0, result.stderr[-3000:]
    run = json.loads(result.stdout)
    assert run == {"steps": 50, "final": simulate(build({"duration": 0.05})).position[-1].tolist(), "pinocchio": False}


def test_a_urdf_arm_needs_pinocchio_and_imports_it_only_when_built():
    result = without_pinocchio(BUILD_URDF)
    assert result.returncode != 0 and "Pinocchio is not importable in this test" in result.stderr
    assert "urdf_parameters" in result.stderr  # refused where model 'urdf' is read, not before
