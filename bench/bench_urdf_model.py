"""Benchmark: the URDF model's calls per joint count, against the compiled 2-link kernel.

For n = 2 (a planar 2-link URDF written here), 6 (UR5) and 7 (Panda arm, fingers locked):
``UrdfArm.terms`` (M, C, G), ``UrdfArm.forward_dynamics`` (ABA) and one ``UrdfPlant.apply``
(a 1 ms period, 4 RK4 substeps = 16 ABA calls); and the core's compiled eq 53
``manipulator_terms`` through its numba dispatcher for comparison. Prints the median over
``--repeats`` batches of the time per call, in microseconds.

    .venv/bin/python bench/bench_urdf_model.py [--repeats 7] [--calls 2000]
"""

from __future__ import annotations

import argparse
import statistics
import sysconfig
import time
from pathlib import Path

import numpy as np

from fts_control.core.models import manipulator_terms
from fts_control.core.parameters import build
from fts_control.core.urdf_model import UrdfArm
from fts_control.core.components import UrdfPlant

ROBOTS = Path(sysconfig.get_paths()["purelib"]) / "cmeel.prefix" / "share" / "example-robot-data" / "robots"


def planar_two_link_urdf() -> str:
    """Two links of 1 kg and 1 m with their inertia about the centre, hinges about y."""
    inertia = '<inertia ixx="0.01" ixy="0" ixz="0" iyy="0.08" iyz="0" izz="0.08"/>'

    def link(name):
        return f'<link name="{name}"><inertial><origin xyz="0.5 0 0"/><mass value="1"/>{inertia}</inertial></link>'

    def joint(name, parent, child, x):
        return (f'<joint name="{name}" type="revolute"><parent link="{parent}"/><child link="{child}"/>'
                f'<origin xyz="{x} 0 0"/><axis xyz="0 1 0"/><limit effort="50" lower="-3" upper="3" velocity="5"/>'
                '</joint>')

    return (f'<robot name="planar"><link name="base"/>{link("l1")}{link("l2")}'
            f'{joint("j1", "base", "l1", 0)}{joint("j2", "l1", "l2", 1)}</robot>')


def per_call_us(function, calls: int, repeats: int) -> float:
    function()  # warm up (and compile, for a numba kernel)
    samples = []
    for _ in range(repeats):
        start = time.perf_counter()
        for _ in range(calls):
            function()
        samples.append((time.perf_counter() - start) / calls * 1e6)
    return statistics.median(samples)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--repeats", type=int, default=7)
    parser.add_argument("--calls", type=int, default=2000)
    args = parser.parse_args()
    arms = {
        "planar 2-link": UrdfArm.from_urdf(planar_two_link_urdf()),
        "UR5": UrdfArm.from_urdf(ROBOTS / "ur_description" / "urdf" / "ur5_robot.urdf"),
        "Panda arm": UrdfArm.from_urdf(ROBOTS / "panda_description" / "urdf" / "panda.urdf"),
    }
    rng = np.random.default_rng(0)
    print(f"{'arm':14s} {'n':>2s} {'terms':>9s} {'ABA':>9s} {'plant period':>13s}   (median us per call)")
    for label, arm in arms.items():
        q, dq, torque = rng.uniform(-1.0, 1.0, arm.n), rng.uniform(-1.0, 1.0, arm.n), rng.uniform(-5.0, 5.0, arm.n)
        plant = UrdfPlant(arm, 0.001, 4, position=q, velocity=dq)
        terms = per_call_us(lambda: arm.terms(q, dq), args.calls, args.repeats)
        aba = per_call_us(lambda: arm.forward_dynamics(q, dq, torque), args.calls, args.repeats)
        period = per_call_us(lambda: plant.apply(torque), max(args.calls // 10, 1), args.repeats)
        print(f"{label:14s} {arm.n:2d} {terms:9.2f} {aba:9.2f} {period:13.2f}")
    model = build({}).model
    q, dq = np.array([0.3, -0.4]), np.array([0.1, 0.2])
    kernel = per_call_us(lambda: manipulator_terms(model, q, dq), args.calls, args.repeats)
    print(f"{'eq 53 kernel':14s} {2:2d} {kernel:9.2f}   (compiled manipulator_terms via its dispatcher)")


if __name__ == "__main__":
    main()
