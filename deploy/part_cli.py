"""The command lines of the fleet's parts (``tidemark sim|station|agent|bridge|emulate-cars|
record``).

Kept apart from the parts themselves so that building the ``tidemark`` parser imports none of
the simulator, the agent core or their compiled kernels.
"""

from __future__ import annotations

import argparse

from deploy.cli_numbers import (
    baud_rate,
    car_id,
    seconds,
    seconds_or_none,
    tcp_port,
    whole_seconds,
)
from scenario.part_args import add_fleet_argument, add_scenario_arguments
from tidemark.membership import EXIT_INJECTED
from tidemark.zenoh_config import add_zenoh_arguments

TICK_TIMEOUT_S = 1.0
"""Default lockstep wait for a tick's answers [s wall]."""
STARTUP_TIMEOUT_S = 60.0
"""Default wait for every scenario car's agent and the station before the first tick [s wall]."""
BAUD = 115200
"""Default baud rate of the radio's serial port (docs/radio.md)."""
SILENT_AFTER_S = 1.0
"""Default silence after which the bridge reports a car lost [s wall] (radio_bridge.uplink)."""
AGENT_TIMEOUT_S = 0.5
"""Default age after which the bridge stops repeating an agent's command [s wall]
(radio_bridge.downlink)."""


def add_report_argument(parser: argparse.ArgumentParser) -> None:
    parser.add_argument(
        "--report", metavar="FILE", help="write this part's report (JSON) here when it ends"
    )


def configure_sim(parser: argparse.ArgumentParser) -> None:
    add_scenario_arguments(parser)
    add_fleet_argument(parser)
    add_report_argument(parser)
    parser.add_argument("--out", metavar="DIR", required=True, help="output folder")
    parser.add_argument(
        "--tick-timeout",
        type=seconds,
        default=TICK_TIMEOUT_S,
        metavar="S",
        help=f"lockstep: longest wait for a tick's answers [s wall] (default {TICK_TIMEOUT_S:g})",
    )
    parser.add_argument(
        "--startup-timeout",
        type=seconds,
        default=STARTUP_TIMEOUT_S,
        metavar="S",
        help="longest wait for the scenario's agents and the station before the first tick "
        f"[s wall] (default {STARTUP_TIMEOUT_S:g})",
    )
    parser.add_argument("--no-record", action="store_true", help="do not write run.rrd")
    parser.add_argument(
        "--recording-id", metavar="ID", help="the Rerun recording id (default: a new UUID)"
    )
    add_viewer_port_argument(parser)
    add_zenoh_arguments(parser, user="world")


def add_viewer_port_argument(parser: argparse.ArgumentParser) -> None:
    parser.add_argument(
        "--viewer-port",
        type=tcp_port,
        metavar="PORT",
        help="also serve the recording live on 127.0.0.1:PORT for a Rerun viewer",
    )


def configure_recorder(parser: argparse.ArgumentParser) -> None:
    add_scenario_arguments(parser)
    add_fleet_argument(parser)
    add_report_argument(parser)
    parser.add_argument("--out", metavar="DIR", required=True, help="output folder (run.rrd)")
    parser.add_argument(
        "--recording-id", metavar="ID", help="the Rerun recording id (default: a new UUID)"
    )
    add_viewer_port_argument(parser)
    add_zenoh_arguments(parser, user="recorder")


def configure_station(parser: argparse.ArgumentParser, user: str = "station") -> None:
    add_scenario_arguments(parser)
    add_fleet_argument(parser)
    add_report_argument(parser)
    add_zenoh_arguments(parser, user=user)


def configure_agent(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--car", type=car_id, required=True, metavar="ID", help="the car's id")
    parser.add_argument(
        "--join-at-s",
        type=whole_seconds,
        metavar="S",
        help="join the running fleet at S seconds of simulated time, silent until then; "
        "under lockstep the run is the same every time (docs/processes.md)",
    )
    parser.add_argument(
        "--exit-at-s",
        type=seconds,
        metavar="S",
        help="end this agent at S seconds of simulated time without a word, as a crash would "
        f"(exit {EXIT_INJECTED}; a drop-out on purpose)",
    )
    configure_station(parser, user="car")


def configure_status(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--fleet", required=True, metavar="NAME", help="the fleet to look at")
    parser.add_argument(
        "--listen",
        type=seconds_or_none,
        default=1.0,
        dest="listen_s",
        metavar="S",
        help="how long to count messages for the rates [s wall] (default 1; 0: list the live "
        "parts only)",
    )
    parser.add_argument("--json", action="store_true", help="print JSON instead of a table")
    add_zenoh_arguments(parser)


def add_port_arguments(parser: argparse.ArgumentParser, required: bool = True) -> None:
    parser.add_argument(
        "--port",
        metavar="DEV",
        required=required,
        help="serial port of the radio, e.g. /dev/ttyUSB0 (reopened when it comes back)",
    )
    parser.add_argument(
        "--baud",
        type=baud_rate,
        default=BAUD,
        metavar="N",
        help=f"baud rate of the serial port (default {BAUD})",
    )


def configure_bridge(parser: argparse.ArgumentParser) -> None:
    add_scenario_arguments(parser)
    add_fleet_argument(parser)
    add_report_argument(parser)
    add_port_arguments(parser)
    parser.add_argument(
        "--poses",
        action=argparse.BooleanOptionalAction,
        default=True,
        help="relay the camera's poses to the cars as POSE frames (default: yes)",
    )
    parser.add_argument(
        "--silent-after",
        type=seconds,
        default=SILENT_AFTER_S,
        metavar="S",
        help=f"report a car lost after this long without a frame [s] (default {SILENT_AFTER_S:g})",
    )
    parser.add_argument(
        "--agent-timeout",
        type=seconds,
        default=AGENT_TIMEOUT_S,
        metavar="S",
        help="send stops instead of an agent's command once it is this old [s] "
        f"(default {AGENT_TIMEOUT_S:g})",
    )
    parser.add_argument(
        "--end-after",
        type=seconds,
        metavar="S",
        help="end S seconds after the first samples published (default: run until stopped)",
    )
    add_zenoh_arguments(parser, user="bridge")


def configure_emulator(parser: argparse.ArgumentParser) -> None:
    add_scenario_arguments(parser)
    add_fleet_argument(parser)
    add_report_argument(parser)
    add_port_arguments(parser)
    parser.add_argument("--out", metavar="DIR", required=True, help="output folder")
    parser.add_argument(
        "--startup-timeout",
        type=seconds,
        default=STARTUP_TIMEOUT_S,
        metavar="S",
        help="longest wait for the bridge, the station, the agents and the port before the "
        f"cars start [s wall] (default {STARTUP_TIMEOUT_S:g})",
    )
    add_zenoh_arguments(parser, user="emulator")
