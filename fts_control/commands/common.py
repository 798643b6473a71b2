"""Options shared by the sub-commands that take a parameter set (simulate, bringup, ...)."""

from __future__ import annotations

import argparse
import sys
from typing import Any

import yaml

from ..config_files import scenario_file
from ..core.parameters import ParameterError, SystemConfig, build, load_parameter_file


def add_parameter_options(parser: argparse.ArgumentParser) -> None:
    """--params, --scenario, --controller, --no-compensator, --q0, --tau-max, --duration, --set."""
    group = parser.add_argument_group("parameters (applied in this order)")
    group.add_argument("--params", metavar="FILE", help="ROS 2 params YAML (default: the packaged config/scenarioN.yaml)")
    group.add_argument("--scenario", type=int, choices=(1, 2), help="Section 5 scenario; selects config/scenarioN.yaml when --params is not given")
    group.add_argument("--controller", type=int, choices=(1, 2, 3, 4), help="controller variant (eq 41, 54, 55, 56)")
    group.add_argument("--no-compensator", action="store_true", help="switch the FTSC (eq 34-35) off")
    group.add_argument("--q0", type=float, nargs="+", metavar="RAD", help="initial joint positions")
    group.add_argument("--tau-max", type=float, nargs="+", metavar="NM", help="torque limit, one value for all joints or one per joint ('inf' for none)")
    group.add_argument("--duration", type=float, metavar="S", help="run length [s]")
    group.add_argument("--set", action="append", default=[], metavar="NAME=VALUE", help="any schema parameter, VALUE in YAML (e.g. --set reaching.boundary_layer=0.05)")


def add_domain_option(parser: argparse.ArgumentParser) -> None:
    """--domain-id: the ROS_DOMAIN_ID of a command's node processes."""
    parser.add_argument("--domain-id", type=int, default=None, choices=range(0, 233), metavar="0-232",
                        help="ROS_DOMAIN_ID of the children (default: from the pid, 1..100)")


def add_priority_option(parser: argparse.ArgumentParser,
                        help: str = "run the four nodes under SCHED_FIFO with this priority, as realtime control loops "
                                    "(needs CAP_SYS_NICE or an rtprio limit; 0, the default: normal scheduling)") -> None:
    """--priority: the node processes' SCHED_FIFO priority (the nodes' own --priority); ``help``
    for a command that uses it otherwise."""
    parser.add_argument("--priority", type=int, default=0, choices=range(0, 100), metavar="0-99", help=help)


def parameter_values(args: argparse.Namespace) -> dict[str, Any]:
    """The override dictionary that the options describe (not yet validated)."""
    path = args.params or scenario_file(args.scenario or 1)
    values = load_parameter_file(path)
    if args.scenario is not None:
        values["scenario"] = args.scenario
    if args.controller is not None:
        values["controller.variant"] = args.controller
    if args.no_compensator:
        values["compensator.enabled"] = False
    if args.q0 is not None:
        values["initial_position"] = args.q0
    if args.tau_max is not None:
        values["tau_max"] = args.tau_max  # one value stands for every joint (the schema expands it)
    if args.duration is not None:
        values["duration"] = args.duration
    for assignment in args.set:
        name, separator, text = assignment.partition("=")
        if not separator:
            raise ParameterError(f"--set {assignment!r}: expected NAME=VALUE")
        values[name.strip()] = yaml.safe_load(text)
    return values


def configured(args: argparse.Namespace) -> SystemConfig | None:
    """Build the SystemConfig, or print the one-line parameter error and return None."""
    try:
        return build(parameter_values(args))
    except (ParameterError, FileNotFoundError) as error:
        print(f"fts-control: {error}", file=sys.stderr)
        return None
