"""numba's private options (``_nrt=False``, a dispatcher's entry point) are used only with the
releases they were verified with; any other release takes numba's public path, with one warning,
and computes the very same numbers."""

from __future__ import annotations

import json
import os
import subprocess
import sys

import numpy as np
import pytest

numba = pytest.importorskip("numba")

from fts_control.core import jit  # noqa: E402
from fts_control.core.functions import saturate  # noqa: E402
from fts_control.core.parameters import build  # noqa: E402
from fts_control.simulation.loop import _closed_loop_periods, simulate, simulate_stepwise  # noqa: E402

#: A short run of the compiled loop (the allocation-free kernel) and of the components (the entry
#: points), printed as JSON; ``numba.__version__`` may be replaced before fts_control is imported.
RUN = """
import json, sys, warnings
import numba
if sys.argv[1]:
    numba.__version__ = sys.argv[1]
with warnings.catch_warnings(record=True) as caught:
    warnings.simplefilter("always")
    from fts_control.core import jit
    from fts_control.core.parameters import build
    from fts_control.simulation.loop import _closed_loop_periods, simulate, simulate_stepwise
config = build({"duration": 0.05})
print(json.dumps({
    "private_options": jit.PRIVATE_OPTIONS,
    "loop_nrt": _closed_loop_periods.targetoptions.get("_nrt", True),
    "warnings": [str(w.message) for w in caught if "verified with" in str(w.message)],
    "compiled": simulate(config).position.tolist(),
    "stepwise": simulate_stepwise(config).position.tolist(),
}))
"""


def run(version: str, tmp_path) -> dict:
    """RUN in a fresh interpreter with its own numba cache (numba's cache index does not tell a
    kernel compiled with the runtime from one without)."""
    env = dict(os.environ, NUMBA_CACHE_DIR=str(tmp_path / "numba-cache"))
    result = subprocess.run([sys.executable, "-c", RUN, version], capture_output=True, text=True, timeout=600, env=env)
    assert result.returncode == 0, result.stderr[-3000:]
    return json.loads(result.stdout)


@pytest.mark.parametrize("version, verified", [
    ("0.68.0", True), ("0.68.1", True), ("0.68.2rc1", True),
    ("0.67.1", False), ("0.69.0", False), ("1.68.1", False), ("0.6.8", False), ("unknown", False),
])
def test_only_the_verified_numba_releases_use_the_private_options(version, verified):
    assert jit.verified_numba(version) is verified


def test_the_pinned_numba_is_a_verified_release():
    # requirements/python.txt pins numba; a new pin needs its private options verified first
    assert jit.verified_numba(numba.__version__) and jit.PRIVATE_OPTIONS


def test_the_fallback_compiles_with_the_runtime_and_calls_the_dispatcher(monkeypatch, tmp_path):
    def clip_into(value, limit, out):
        for i in range(value.shape[0]):
            out[i] = min(max(value[i], -limit[i]), limit[i])

    value, limit = np.array([-3.0, 0.25, 7.0]), np.array([1.0, 2.0, 5.0])
    results = {}
    for private in (True, False):
        monkeypatch.setattr(jit, "PRIVATE_OPTIONS", private)
        monkeypatch.setattr(numba.config, "CACHE_DIR", str(tmp_path / str(private)))  # one cache per path
        compiled = jit.kernel(clip_into, allocation_free=True)
        assert compiled.targetoptions.get("_nrt", True) is not private
        call = jit.entry_point(compiled, value, limit, np.empty(3))
        assert (call is compiled) is not private
        out = np.empty(3)
        call(value, limit, out)
        results[private] = out
        assert (jit.entry_point(saturate, value, limit) is saturate) is not private
    assert results[True].tolist() == results[False].tolist() == [-1.0, 0.25, 5.0]


@pytest.mark.slow  # compiles every kernel from scratch
def test_an_unverified_numba_warns_once_and_simulates_the_same_numbers(tmp_path):
    fallback = run("0.1.0", tmp_path)
    assert not fallback["private_options"] and fallback["loop_nrt"] is True
    assert len(fallback["warnings"]) == 1 and "numba 0.1.0 is outside the releases" in fallback["warnings"][0]
    config = build({"duration": 0.05})
    assert _closed_loop_periods.targetoptions["_nrt"] is False  # this interpreter's: the verified path
    expected = simulate(config).position.tolist()
    assert len(expected) == 50 and expected == simulate_stepwise(config).position.tolist()
    assert fallback["compiled"] == fallback["stepwise"] == expected
