"""plant_node: the true arm (saturation, disturbance, RK4) stepping in lockstep or in real time.

lockstep: publishes state k stamped t_k and waits for the stamped command of step k.
realtime: behaves like a ros2_control driver: steps on a wall-clock timer, stamps each state with
the node's clock and holds the newest plain effort command.
"""

from __future__ import annotations

import math
import sys
import time

import numpy as np

from ..core.components import ManipulatorPlant
from ..wire.cdr import clock_cdr
from ..wire.codecs import CommandCodec, StampedArray, step_time_ns
from ..wire.topics import CLOCK, COMMAND_STAMPED, EFFORT_COMMAND, JOINT_STATES
from ..logic.rates import latency_summary
from .arguments import NodeOptions
from .graph_node import GraphNode
from .process import run_node

NAME = "plant_node"
START_CHECK_PERIOD = 0.01  # s between two checks that the graph is connected
RESEND_INTERVAL = 0.2  # s without the command of the current step before lockstep resends the state


class PlantNode(GraphNode):
    """Publishes state k, applies the command of step k over [t_k, t_{k+1}], publishes k+1."""

    def __init__(self, options: NodeOptions):
        super().__init__(NAME, options)
        ManipulatorPlant(self.config).apply(np.zeros(len(self.joints)))  # load the kernels now
        self.plant = ManipulatorPlant(self.config)
        self.lockstep = options.mode == "lockstep"
        self.publisher = self.create_graph_publisher(JOINT_STATES)
        self.clock_publisher = self.create_graph_publisher(CLOCK)
        self.clock_every = self.config.values["trajectory.block_steps"]
        if self.lockstep:
            self.subscribe_stamped(COMMAND_STAMPED, self.on_command)
        else:
            self._subscribe_decoded(EFFORT_COMMAND, CommandCodec(self.config.joint_names).decode, self.on_plain_command)
        self.newest_plain: np.ndarray | None = None
        self.command_fresh = False  # realtime: a command arrived since the newest state went out
        steps = self.config.steps
        self.published_at = np.full(steps + 1, np.nan)  # monotonic time state k was first sent
        self.latency = np.full(steps + 1, np.nan)  # state k sent -> command k received [s]
        self.started_at = self.finished_at = None
        self.last_sent = 0.0
        self.start_timer = self.create_timer(START_CHECK_PERIOD, self.start_when_connected)
        self.get_logger().info(
            f"{options.mode} mode, joints {list(self.config.joint_names)}, scenario {self.config.scenario}, "
            f"{steps} steps of {self.period} s from q0 = {self.config.initial_position.tolist()}; starts once "
            f"{options.subscribers} listeners subscribe to {self.resolve_topic_name(JOINT_STATES.local)}")
        self.step_timer = None

    def start_when_connected(self) -> None:
        # matched by the middleware, not only discovered: a state sent to a listener the writer has
        # not matched yet is lost to it (the monitor then missed steps 0-2 of a run)
        command_topic = COMMAND_STAMPED if self.lockstep else EFFORT_COMMAND
        if self.step_timer is not None:  # started: an expiry queued before destroy_timer still runs
            return
        if (self.publisher.get_subscription_count() < self.options.subscribers
                or (self.lockstep and self.clock_publisher.get_subscription_count() < 1)
                or self.count_publishers(command_topic.local) < 1):
            return
        self.destroy_timer(self.start_timer)
        self.started_at = time.monotonic()
        self.get_logger().info(f"graph connected: running {self.config.steps} steps in {self.options.mode} mode")
        self.publish_state()
        if self.lockstep:
            self.step_timer = self.create_timer(RESEND_INTERVAL / 2, self.resend_if_waiting)
        else:
            self.step_timer = self.create_timer(self.period, self.tick)

    # ---- state -----------------------------------------------------------------------------
    def publish_state(self) -> None:
        plant, k = self.plant, self.plant.step_index
        if self.lockstep:
            message = self.state_codec.encode(k, plant.position, plant.velocity, plant.applied_torque)
        else:
            message = self.state_codec.encode_at(self.get_clock().now().nanoseconds, plant.position, plant.velocity,
                                                 plant.applied_torque)
            self.command_fresh = False
        self.last_sent = time.monotonic()
        first = math.isnan(self.published_at[k])  # math: a tenth of np.isnan's cost on one value
        if first:
            self.published_at[k] = self.last_sent
        self.publisher.publish(message)
        if self.lockstep and first and k % self.clock_every == 0:  # after the state, which the chain waits
            self.publish_clock(k)  # for: the trajectory node keeps blocks ahead of the clock

    def publish_clock(self, step: int) -> None:
        self.clock_publisher.publish(clock_cdr(step_time_ns(step, self.period)))

    def resend_if_waiting(self) -> None:
        """Lockstep: a state whose command has not come back in RESEND_INTERVAL is sent again,
        with the newest clock (a lost one would leave the trajectory unpublished)."""
        if not self.done and time.monotonic() - self.last_sent > RESEND_INTERVAL:
            self.count("resends")
            k = self.plant.step_index
            self.publish_clock(k - k % self.clock_every)
            self.publish_state()

    def advance(self, torque: np.ndarray) -> None:
        self.plant.apply(torque)
        self.step = self.plant.step_index
        self.output_rate.tick()
        self.publish_state()  # the final state (k = steps) carries the torque of the last step
        if self.step >= self.config.steps:
            self.done = True
            self.finished_at = time.monotonic()
            self.destroy_timer(self.step_timer)
            self.get_logger().info(f"done: {self.step} steps")
            self.publish_status()
            if self.options.exit_when_done:
                self.context.shutdown()  # ends the spin loop: a clean exit, 0

    # ---- commands --------------------------------------------------------------------------
    def on_command(self, command: StampedArray) -> None:
        k = command.step
        if k < self.latency.size and math.isnan(self.latency[k]) and not math.isnan(self.published_at[k]):
            self.latency[k] = time.monotonic() - self.published_at[k]
        if self.done:
            return
        if k != self.plant.step_index:
            self.count("duplicates" if k < self.plant.step_index else "unexpected")
            return
        self.advance(command["command"])

    def on_plain_command(self, command: np.ndarray) -> None:
        """realtime: the newest command, held from the next tick on (as a driver does)."""
        k = self.plant.step_index
        if not self.command_fresh and k < self.latency.size and math.isnan(self.latency[k]):
            self.latency[k] = time.monotonic() - self.published_at[k]
        self.newest_plain = command
        self.command_fresh = True

    def tick(self, now: float | None = None) -> None:
        """Realtime: hold the newest command over every period that has ended by ``now``
        (monotonic seconds; default: the present).

        Simulation time stays locked to the wall clock: a tick that comes late (a loaded host)
        steps the plant once per period missed, each step counted in ``caught_up``, instead of
        letting the simulated arm fall behind real time; a tick that comes before the next
        period has ended (the executor firing missed ticks back to back after a stall) steps
        nothing, so the plant never runs ahead of it.
        """
        now = time.monotonic() if now is None else now
        due = int((now - self.started_at) / self.period)
        missed = due - self.plant.step_index - 1
        if missed > 0:
            self.count("caught_up", missed)
        while not self.done and self.plant.step_index < due:
            if not self.command_fresh:
                self.count("late_commands")
            self.advance(np.zeros(len(self.joints)) if self.newest_plain is None else self.newest_plain)

    def status(self) -> dict:
        status = super().status()
        finished = self.finished_at if self.finished_at is not None else time.monotonic()
        elapsed = finished - self.started_at if self.started_at is not None else 0.0
        status.update({
            "steps_target": self.config.steps,
            "elapsed_s": elapsed,
            "steps_per_s": self.step / elapsed if elapsed > 0 and self.step > 0 else 0.0,
            "latency_ms": latency_summary(self.latency[np.isfinite(self.latency)]),
        })
        return status


def main(args: list[str] | None = None) -> int:
    return run_node(PlantNode, NAME, args)


if __name__ == "__main__":
    sys.exit(main())
