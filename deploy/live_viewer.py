"""``tidemark run --viewer``: where the live recording is served and the command that opens it.

The process that writes ``run.rrd`` (the in-process runner, the simulated world, or the
recorder of a radio run) also serves the recording to Rerun viewers on 127.0.0.1 at one port
(`sim_world.recorder.Recorder`'s ``viewer_port``). This module only names things: the port (the
user's, or a free one), the URL a viewer connects to, and the command line to print. It imports
neither rerun nor the simulator.
"""

from __future__ import annotations

import argparse
import socket
import sys
from pathlib import Path

from deploy.cli_numbers import tcp_port

HOST = "127.0.0.1"


def add_viewer_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument(
        "--viewer",
        action="store_true",
        help="also serve the recording live on 127.0.0.1 for a Rerun viewer, and print the "
        "command that opens it",
    )
    parser.add_argument(
        "--viewer-port",
        type=tcp_port,
        metavar="PORT",
        help="loopback port of the live recording (implies --viewer; default: a free one)",
    )


def wanted(args: argparse.Namespace) -> bool:
    """Whether the run's options ask for a live viewer."""
    return bool(getattr(args, "viewer", False)) or getattr(args, "viewer_port", None) is not None


def viewer_port(args: argparse.Namespace) -> int:
    """The port given with --viewer-port, else one free on 127.0.0.1 a moment ago; a
    ValueError names a given port that is out of range or taken."""
    port = args.viewer_port
    if port is not None and not 0 < port < 65536:
        raise ValueError(f"--viewer-port {port} is not a TCP port (1..65535)")
    with socket.socket(socket.AF_INET, socket.SOCK_STREAM) as sock:
        try:
            sock.bind((HOST, 0 if port is None else port))
        except OSError as exc:
            message = f"--viewer-port {port}: cannot listen on {HOST}: {exc.strerror}"
            raise ValueError(message) from None
        return sock.getsockname()[1]


def viewer_url(port: int) -> str:
    """The URL of the live recording served at `port` (the form Rerun's relay server names)."""
    return f"rerun+http://{HOST}:{port}/relay"


def viewer_command(url: str) -> str:
    """The shell command that opens a Rerun viewer on the live recording at `url`: the
    ``rerun`` beside this Python (a virtual environment's), else the one on PATH."""
    beside = Path(sys.executable).parent / "rerun"
    rerun = str(beside) if beside.is_file() else "rerun"
    return f"{rerun} --connect {url}"


def announce(url: str) -> None:
    """Tell the user (stderr) how to watch the run live."""
    print(
        f"tidemark: the recording is live at {url}; watch it with: {viewer_command(url)}",
        file=sys.stderr,
        flush=True,
    )
