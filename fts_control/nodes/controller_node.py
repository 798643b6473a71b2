"""controller_node: NFSMC + FTSC + saturation (eq 31-35, 41, 11) with the safety rules of docs/topics.md.

realtime (the default, for hardware): computes on the arrival of each fresh state, with the
newest disturbance estimate it holds and the goal sampled at the state's stamp, and publishes
only the effort command per state; its diagnostics go out in blocks on /controller/state.
lockstep: computes step k once state k, estimate k and a goal covering t_k are all in, and
publishes every output per step (the stamped command the plant waits for, internals, desired).
"""

from __future__ import annotations

import sys
import time
from functools import partial

import numpy as np

from ..core.components import SaturatedController
from ..core.prediction import StatePredictor
from ..logic.joint_trajectory import GoalError, JointTrajectoryGoal, TrajectoryFollower
from ..logic.lockstep import StepJoiner
from ..wire.cdr import CdrError, read_joint_trajectory
from ..wire.codecs import (
    CommandCodec, ControllerStateCodec, JointSample, NANOSECONDS, StampedArray, all_finite, stamp_key, stamp_ns_from_key, step_time_ns,
)
from ..wire.topics import (
    COMMAND_STAMPED, CONTROLLER_INTERNALS, CONTROLLER_STATE, DESIRED_TRAJECTORY, DISTURBANCE_ESTIMATE, EFFORT_COMMAND, GOAL_SUBSCRIPTION, JOINT_TRAJECTORY,
)
from ..logic.realtime import EstimateHolder, Freshness, StateClock, Watchdog
from .arguments import NodeOptions
from .controller_state import ControllerStatePublisher
from .follow_joint_trajectory import FollowJointTrajectoryServer
from .graph_node import WARNING_THROTTLE, GraphNode
from .process import run_node
from .ros_interfaces import message_type, qos_profile

NAME = "controller_node"


class ControllerNode(GraphNode):
    """The saturated controller between a driver's /joint_states and its effort command."""

    def __init__(self, options: NodeOptions):
        super().__init__(NAME, options)
        self.controller = SaturatedController(self.config)
        # realtime: the law acts on the state predicted for the command's arrival (controller.latency)
        self.predictor = StatePredictor(self.config, self.config.values["controller.latency"] if options.mode == "realtime" else 0.0)
        self._warm_up()
        n = len(self.joints)
        self._zeros, self._ones = np.zeros(n), np.ones(n)  # finite checks, the safe flag
        self.realtime = options.mode == "realtime"
        self.follower = TrajectoryFollower(self.config.joint_names)
        self.early_goals: list[JointTrajectoryGoal] | None = []  # realtime: goals before the first state
        if not self.realtime:  # simulation time starts at rest at the initial position
            self.follower.hold(self.config.initial_position, 0)
            self.early_goals = None
        self.command_codec = CommandCodec(self.config.joint_names)
        self.plain_publisher = self.create_graph_publisher(EFFORT_COMMAND)
        if self.realtime:  # per state the command only; every output's diagnostics in blocks
            block = self.config.values["controller.state_block"]
            self.diagnostics = ControllerStateCodec(self.config.joint_names, block)
            self.state_publisher = self.create_graph_publisher(CONTROLLER_STATE, rows_per_sample=block)
            self._no_internals = (self._zeros,) * len(CONTROLLER_INTERNALS.fields)  # a safe command's row
            self._no_desired = (self._zeros,) * len(DESIRED_TRAJECTORY.fields)
        else:  # lockstep: the plant waits for the stamped command; every output per step
            self.stamped_publisher = self.create_graph_publisher(COMMAND_STAMPED)
            self.internals_publisher = self.create_graph_publisher(CONTROLLER_INTERNALS)
            self.desired_publisher = self.create_graph_publisher(DESIRED_TRAJECTORY)
        self.clock = self.get_clock()
        self.last_command = self._zeros.copy()
        self.newest_state: JointSample | None = None
        self.state_clock = StateClock(self.live["safety.input_timeout"])
        self.watchdog = Watchdog(self.live["safety.input_timeout"])
        self.estimates = EstimateHolder(self.live["safety.estimate_max_age"])
        self.joiner = StepJoiner(("state", "estimate"))
        self.subscribe_joint_states(self.on_state, require_effort=False)  # a real arm may not report effort
        if self.realtime:  # only the estimate itself is used
            self._subscribe_decoded(DISTURBANCE_ESTIMATE, partial(self.codec(DISTURBANCE_ESTIMATE).decode_field, field="d_hat"),
                                    self.on_realtime_estimate)
        else:
            self.subscribe_stamped(DISTURBANCE_ESTIMATE, self.on_estimate)
        self.create_subscription(message_type(JOINT_TRAJECTORY), GOAL_SUBSCRIPTION, self.on_goal,
                                 qos_profile(JOINT_TRAJECTORY.qos), raw=True)  # read by wire.cdr: see on_goal
        self.follow_joint_trajectory = FollowJointTrajectoryServer(self) if self.realtime else None
        self.controller_state = ControllerStatePublisher(self) if self.realtime else None
        self.watchdog_timer = None
        if self.realtime:
            self.arm_watchdog()
        self.get_logger().info(
            f"{options.mode} mode, joints {list(self.config.joint_names)}, controller {self.config.values['controller.variant']}, "
            f"tau_max {self.config.torque_limit.tolist()} N m, goals on {self.resolve_topic_name(GOAL_SUBSCRIPTION)}, "
            f"commands on {self.resolve_topic_name(EFFORT_COMMAND.local)}, safe action {self.live['safety.stale_action']} after "
            f"{self.live['safety.input_timeout']} s without a state")

    def _warm_up(self) -> None:
        """Load the compiled kernels now rather than at the first state."""
        n = len(self.joints)
        SaturatedController(self.config).step(self.config.initial_position, self.config.initial_velocity,
                                              *(np.zeros(n) for _ in range(4)))

    def arm_watchdog(self) -> None:
        """The watchdog's timer at its check period (a fraction of the input timeout, not every
        period: each state only feeds the watchdog, nothing is reset per state). It measures the
        time since the newest state on the host's steady clock (no ROS time object per state;
        a paused /clock does not hide that states stopped)."""
        if self.watchdog_timer is not None:
            self.destroy_timer(self.watchdog_timer)
        self.watchdog_timer = self.create_timer(self.watchdog.check_period, self.check_state)

    def on_parameters_changed(self) -> None:
        period = self.watchdog.check_period
        self.watchdog.set_timeout(self.live["safety.input_timeout"])
        self.estimates.set_max_age(self.live["safety.estimate_max_age"])
        if self.realtime and self.watchdog.check_period != period:
            self.arm_watchdog()

    # ---- inputs ----------------------------------------------------------------------------
    def now_ns(self) -> int:
        """The node's time: its clock in realtime, the newest state's simulation time in lockstep."""
        if self.realtime:
            return self.clock.now().nanoseconds
        return 0 if self.newest_state is None else self.newest_state.stamp_ns

    def on_goal(self, raw: bytes) -> None:
        """A JointTrajectory on ~/joint_trajectory, read from its bytes: rclpy's message objects
        cost several milliseconds for a goal of hundreds of points, states waiting meanwhile."""
        now_ns = self.now_ns()
        try:
            goal = JointTrajectoryGoal.from_arrays(
                read_joint_trajectory(raw), self.config.joint_names, now_ns,
                allow_nonzero_velocity_at_end=self.live["allow_nonzero_velocity_at_trajectory_end"])
        except (GoalError, CdrError) as error:
            self.count("rejected_goals")
            self.get_logger().error(f"rejected goal on {GOAL_SUBSCRIPTION}: {error}; the current goal stays")
            return
        self.count("goals")
        if self.follow_joint_trajectory is not None:
            self.follow_joint_trajectory.preempt(f"a JointTrajectory on {GOAL_SUBSCRIPTION} replaced it")
        if self.early_goals is not None:
            self.early_goals.append(goal)  # accepted once the first state says where the arm is
            return
        self.follower.accept(goal)
        if not self.realtime:
            self.compute_complete_steps()

    def on_realtime_estimate(self, estimate: tuple[int, np.ndarray]) -> None:
        """Realtime: (the key of the estimate's state, d_hat)."""
        key, d_hat = estimate
        self.estimates.offer(d_hat, stamp_ns_from_key(key))

    def on_estimate(self, estimate: StampedArray) -> None:
        self.count_outcome(self.joiner.add("estimate", estimate.step, estimate))
        self.compute_complete_steps()

    def on_state(self, state: JointSample) -> None:
        self.newest_state = state
        if self.realtime:
            self.on_realtime_state(state)
        elif state.step == self.joiner.computed_step:
            self.count("duplicates")  # the plant resends a state whose command it did not get
            self.publish_command(self.step, self.last_command, safe=False)
        else:
            self.count_outcome(self.joiner.add("state", state.step, state))
            self.compute_complete_steps()

    def on_realtime_state(self, state: JointSample) -> None:
        interval = self.state_clock.classify(state.stamp_ns)
        if not interval.accepted:
            self.count(interval.arrival.value)
            return
        self.count("states")
        if self.watchdog.feed(time.monotonic_ns()) is Freshness.FRESH_AGAIN:
            self.get_logger().info("states again: control resumed")
        if self.early_goals is not None:  # the first state: hold where the arm is until a goal starts
            self.follower.hold(state.position, state.stamp_ns)
            for goal in self.early_goals:
                self.follower.accept(goal)
            self.get_logger().info(f"first state: holding {state.position.tolist()} rad until a goal starts "
                                   f"({len(self.early_goals)} received)")
            self.early_goals = None
        estimate, change = self.estimates.for_state(state.stamp_ns)
        if change is Freshness.WENT_STALE:
            self.count("estimate_lost")
            self.get_logger().warning(
                f"no disturbance estimate within safety.estimate_max_age = {self.live['safety.estimate_max_age']} s "
                f"of the state: controlling without compensation (d_hat = 0) until estimates return "
                f"({self.counters['estimate_lost']} such episodes)", throttle_duration_sec=WARNING_THROTTLE)
        elif change is Freshness.FRESH_AGAIN:
            self.get_logger().info("disturbance estimates again: compensation resumed",
                                   throttle_duration_sec=WARNING_THROTTLE)
        if estimate is None:
            self.count("without_estimate")
            estimate = self._zeros
        step = interval.integration_interval
        self.compute(stamp_key(state.stamp_ns), state, estimate, step)

    def count_outcome(self, outcome: str | None) -> None:
        if outcome is not None:
            self.count(outcome)

    def compute_complete_steps(self) -> None:
        """Lockstep: compute every step whose state and estimate are in and whose goal covers it."""
        for step, inputs in self.joiner.complete():
            if not self.follower.covers(step_time_ns(step, self.period)):
                return  # wait for the goal's next block
            dropped = self.joiner.computed(step)
            if dropped:
                self.count("incomplete", dropped)
            self.compute(step, inputs["state"], inputs["estimate"]["d_hat"], None)

    def check_state(self) -> None:
        """Realtime watchdog, every check period: the safe command while the state is stale,
        and the diagnostics held so far go out with it."""
        if not self.context.ok():
            return  # stopping: nothing more to publish
        change = self.watchdog.check(time.monotonic_ns())
        if change is Freshness.DEFERRED:
            self.count("late_checks")  # this process was not scheduled: queued states go first
        elif change is Freshness.WENT_STALE:
            self.get_logger().warning(
                f"no state for safety.input_timeout = {self.live['safety.input_timeout']} s: "
                f"publishing the safe command ({self.live['safety.stale_action']}) until states return")
        if self.watchdog.stale:
            self.count("safe_commands")
            self.publish_safe_command()
            self.publish_diagnostics()

    # ---- outputs ---------------------------------------------------------------------------
    def compute(self, key: int, state: JointSample, estimate: np.ndarray, interval: float | None) -> None:
        """Control the state with ``estimate``; eta advances over ``interval`` (None: dt)."""
        time = state.stamp_ns / NANOSECONDS
        if self.predictor.latency == 0.0:
            position, velocity, desired = state.position, state.velocity, self.follower.sample(state.stamp_ns)
        else:
            if interval is None:  # after a gap: what the arm held meanwhile is not known
                self.predictor.forget()
            position, velocity = self.predictor.predict(time, state.position, state.velocity, estimate)
            desired = self.follower.sample(state.stamp_ns + round(self.predictor.latency * NANOSECONDS))
        out = self.controller.step(position, velocity, *desired, estimate, interval)
        self.step = key
        if out.compensator_restarted:
            self.count("compensator_restarts")
            self.get_logger().warning("the compensator's state eta became non-finite (an absurd input): it restarts "
                                      f"from 0 ({self.counters['compensator_restarts']} restarts)",
                                      throttle_duration_sec=WARNING_THROTTLE)
        if out.estimate_refused:
            self.count("refused_estimates")
            self.get_logger().warning(
                "refused a disturbance estimate beyond observer.estimate_limit x tau_max (or not finite): this state "
                f"is controlled without it ({self.counters['refused_estimates']} refused)",
                throttle_duration_sec=WARNING_THROTTLE)
        command = self.publish_command(key, out.saturated, safe=False, time=time)
        if command is None:
            return
        self.predictor.sent(time, command)
        self.count("controlled")
        internals = (out.command, out.surface, out.eta, out.excess)
        if self.realtime:
            self.add_diagnostics(key, time, command, False, internals, desired)
        else:
            self.publish_stamped(self.internals_publisher, CONTROLLER_INTERNALS, key, internals, time)
            self.publish_stamped(self.desired_publisher, DESIRED_TRAJECTORY, key, desired, time)

    def publish_safe_command(self) -> None:
        state = self.newest_state
        command = self.controller.safe_command(None if state is None else state.position, self.live["safety.stale_action"])
        key = 0 if state is None else (stamp_key(state.stamp_ns) if self.realtime else state.step)
        time = None if state is None else state.stamp_ns / NANOSECONDS
        command = self.publish_command(key, command, safe=True, time=time)
        if self.realtime:
            self.add_diagnostics(key, 0.0 if time is None else time, command, True, self._no_internals, self._no_desired)

    def publish_command(self, key: int, command: np.ndarray, safe: bool, time: float | None = None) -> np.ndarray | None:
        """Publish ``command`` (realtime: on the effort command topic; lockstep: first the
        stamped copy the plant waits for); a non-finite command becomes the safe one. Every
        command given is sat() already: the controller's step saturates its output, the safe
        command is saturated, a resent command is one published before.

        Returns the torque published, or None when the safe command was published instead.
        """
        if not all_finite(command, self._zeros):
            self.count("nonfinite_outputs")
            if safe:  # a safe command that is not finite: zero torque
                command = self._zeros.copy()
            else:
                self.publish_safe_command()
                return None
        if not safe:
            self.last_command = command
        if not self.realtime:
            self.stamped_publisher.publish(
                self.codec(COMMAND_STAMPED).encode(key, (command, self._ones if safe else self._zeros), time))
        self.plain_publisher.publish(self.command_codec.encode(command))
        self.output_rate.tick()
        return command

    def add_diagnostics(self, key: int, time: float, command: np.ndarray, safe: bool, internals, desired) -> None:
        """Realtime: one output's row of /controller/state, published once its block is full."""
        if self.diagnostics.add(key, time, command, safe, internals, desired):
            self.publish_diagnostics()

    def publish_diagnostics(self) -> None:
        """Realtime: the rows added since the previous /controller/state message, if any."""
        block = self.diagnostics.block()
        if block is not None:
            self.state_publisher.publish(block)
            self.count("state_blocks")

    def status(self) -> dict:
        status = super().status()
        status.update({"state_stale": self.watchdog.stale, "estimate_available": self.estimates.available,
                       "goal_end_s": None if self.early_goals is not None or self.follower.active_goal_end_ns is None
                       else self.follower.active_goal_end_ns / NANOSECONDS})
        return status


def main(args: list[str] | None = None) -> int:
    return run_node(ControllerNode, NAME, args)


if __name__ == "__main__":
    sys.exit(main())
