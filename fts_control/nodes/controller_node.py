"""controller_node: NFSMC + FTSC + saturation (eq 31-35, 41, 11) with the safety rules of docs/topics.md."""

from __future__ import annotations

import sys
import time

import numpy as np

from ..core.components import SaturatedController
from ..messages import (
    COMMAND_STAMPED, CONTROLLER_INTERNALS, DESIRED_TRAJECTORY, DISTURBANCE_ESTIMATE, EFFORT_COMMAND,
    CommandCodec, JointSample, StampedArray, all_finite,
)
from .common import GraphNode, NodeOptions, run_node

NAME = "controller_node"
INPUTS = ("state", "estimate")  # one sample per step; the trajectory comes in blocks, ahead
MAX_PENDING = 32  # incomplete steps kept while waiting for their other inputs
MAX_TRAJECTORY = 10_000  # desired-trajectory steps kept ahead of the newest computed step


class ControllerNode(GraphNode):
    """Computes step k once state k, estimate k and trajectory k are all in, whatever their order."""

    def __init__(self, options: NodeOptions):
        super().__init__(NAME, options)
        self.controller = SaturatedController(self.config)
        self._warm_up()
        self.command_publisher = self.create_graph_publisher(EFFORT_COMMAND)
        self.command_codec = CommandCodec(self.config.joint_names)
        self.stamped_publisher = self.create_graph_publisher(COMMAND_STAMPED)
        self.internals_publisher = self.create_graph_publisher(CONTROLLER_INTERNALS)
        self.pending: dict[int, dict[str, JointSample | StampedArray]] = {}
        self.trajectory: dict[int, StampedArray] = {}
        self.trajectory_timeout_extra = self.config.values["trajectory.block_steps"] * self.period
        self.last_command = np.zeros(len(self.joints))
        self.newest_state: JointSample | None = None
        self.arrival: dict[str, float] = {}
        self.stale = False
        self.subscribe_joint_states(self.on_state, require_effort=False)  # a real arm may not report effort
        self.subscribe_stamped(DESIRED_TRAJECTORY, self.on_trajectory, blocks=True)
        self.subscribe_stamped(DISTURBANCE_ESTIMATE, lambda sample: self.on_input("estimate", sample))
        self._zeros, self._ones = np.zeros(len(self.joints)), np.ones(len(self.joints))  # flags, finite checks
        # realtime: a check one period after the newest command (and every period while none comes)
        self.watchdog = self.create_timer(self.period, self.check_inputs) if options.mode == "realtime" else None

    def _warm_up(self) -> None:
        """Load the compiled kernels now rather than at the first step."""
        n = len(self.joints)
        SaturatedController(self.config).step(self.config.initial_position, self.config.initial_velocity,
                                              *(np.zeros(n) for _ in range(4)))

    # ---- inputs ----------------------------------------------------------------------------
    def on_state(self, state: JointSample) -> None:
        if self.newest_state is None or state.step >= self.newest_state.step:
            self.newest_state = state
        if state.step == self.step and not self.stale:
            self.count("duplicates")  # the plant resends a state whose command it did not get
            self.publish_command(self.step, self.last_command, safe=False)
            return
        self.on_input("state", state)

    def on_input(self, kind: str, sample: JointSample | StampedArray) -> None:
        if sample.step <= self.step:
            self.count("duplicates" if sample.step == self.step else "late")
            return
        self.arrival[kind] = time.monotonic()
        inputs = self.pending.setdefault(sample.step, {})
        if kind in inputs:
            self.count("duplicates")
        inputs[kind] = sample
        if not self.try_compute(sample.step) and len(self.pending) > MAX_PENDING:
            del self.pending[min(self.pending)]
            self.count("incomplete")

    def on_trajectory(self, samples: list[StampedArray]) -> None:
        self.arrival["trajectory"] = time.monotonic()
        for sample in samples:
            if sample.step <= self.step:
                self.count("late")
            elif len(self.trajectory) >= MAX_TRAJECTORY and sample.step not in self.trajectory:
                self.count("trajectory_overflow")  # a publisher far ahead: keep the nearest steps
            else:
                self.trajectory[sample.step] = sample
        for step in sorted(self.pending):  # steps that were waiting for their trajectory
            self.try_compute(step)

    def try_compute(self, step: int) -> bool:
        inputs = self.pending.get(step)
        if inputs is None or len(inputs) < len(INPUTS) or step not in self.trajectory:
            return False
        self.compute(step, inputs, self.trajectory.pop(step))
        return True

    def check_inputs(self) -> None:
        """Realtime watchdog, one period after the newest command and every period while no
        command follows: the safe command while any input is stale."""
        if not self.arrival:
            return  # nothing received yet: nothing to be stale about
        timeout = self.live["safety.input_timeout"]
        age = time.monotonic() - min(self.arrival.get(kind, -np.inf) for kind in INPUTS)
        trajectory_age = time.monotonic() - self.arrival.get("trajectory", -np.inf)
        if age <= timeout and trajectory_age <= timeout + self.trajectory_timeout_extra:
            return
        if not self.stale:
            self.stale = True
            self.get_logger().warning(
                f"input older than safety.input_timeout = {self.live['safety.input_timeout']} s: "
                f"publishing the safe command ({self.live['safety.stale_action']})"
            )
        self.count("safe_commands")
        self.publish_safe_command()

    # ---- outputs ---------------------------------------------------------------------------
    def compute(self, step: int, inputs: dict, trajectory: StampedArray) -> None:
        del self.pending[step]
        if step != self.step + 1:  # steps were skipped: drop what is held for them (the usual next
            for older in [k for k in self.pending if k < step]:  # step holds nothing older)
                del self.pending[older]
                self.count("incomplete")
            for older in [k for k in self.trajectory if k < step]:
                del self.trajectory[older]
        state, estimate = inputs["state"], inputs["estimate"]
        out = self.controller.step(state.position, state.velocity, trajectory["q_d"], trajectory["dq_d"],
                                   trajectory["ddq_d"], estimate["d_hat"])
        self.step = step
        if not all_finite(self.controller.eta, self._zeros):
            self.count("compensator_resets")  # an absurd input made eta non-finite: start afresh
            self.controller.eta = np.zeros(len(self.joints))
        if self.stale:
            self.stale = False
            self.get_logger().info(f"fresh input again at step {step}: control resumed")
        if not self.publish_command(step, out.saturated, safe=False):
            return
        self.publish_stamped(self.internals_publisher, CONTROLLER_INTERNALS, step,
                             (out.command, out.surface, out.eta, out.excess))

    def publish_safe_command(self) -> None:
        position = self.newest_state.position if self.newest_state is not None else None
        step = self.newest_state.step if self.newest_state is not None else 0
        command = self.controller.safe_command(position, self.live["safety.stale_action"])
        self.publish_command(step, command, safe=True)

    def publish_command(self, step: int, command: np.ndarray, safe: bool) -> bool:
        """Publish sat(command) on both command topics; a non-finite command becomes the safe one.

        Returns False when the safe command was published instead.
        """
        command = self.controller.limit(command)
        if not all_finite(command, self._zeros):
            self.count("nonfinite_outputs")
            if safe:  # a safe command that is not finite: zero torque
                command = np.zeros(len(self.joints))
            else:
                self.publish_safe_command()
                return False
        if not safe:
            self.last_command = command
        # the stamped command first: the plant simulator waits for it (a real arm takes the plain
        # one, whose stamped twin then has no subscriber and costs ~15 us)
        self.publish_stamped(self.stamped_publisher, COMMAND_STAMPED, step,
                             (command, self._ones if safe else self._zeros))  # the safe flag
        self.command_publisher.publish(self.command_codec.encode(command))
        self.output_rate.tick()
        if self.watchdog is not None:
            self.watchdog.reset()  # the next check one period after this command
        return True


def main(args: list[str] | None = None) -> int:
    return run_node(ControllerNode, NAME, args)


if __name__ == "__main__":
    sys.exit(main())
