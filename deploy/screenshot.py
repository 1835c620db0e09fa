"""`python -m deploy.screenshot RUN.rrd OUT.png`: a picture of a recording with its blueprint.

Starts a headless Rerun viewer on loopback (a software renderer is enough: Mesa's lavapipe,
`apt-get install libvulkan1 mesa-vulkan-drivers`), opens the recording, waits until it has
loaded and two screenshots in a row are the same (the viewer fetches chunks as the views ask for
them), saves the last one and stops the viewer by its process id. Everything is bounded by
`--timeout`.
"""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import time
from pathlib import Path

from deploy.cli_numbers import seconds
from deploy.cli_parser import OneLineErrorParser
from sim_world.rrd_files import rerun_cli
from tidemark.loopback import free_loopback_port

SETTLE_S = 0.7
"""Time between two screenshots that must match."""
TIMELINE = "sim_time"
"""The timeline the picture is taken on, at its end."""


def screenshot(rrd: Path, png: Path, *, size: str = "1600x900", timeout_s: float = 60.0) -> Path:
    """Write `png`, the viewer showing `rrd` at `size` (logical points, WIDTHxHEIGHT)."""
    from rerun import Viewer  # lazy: the viewer client is only needed here

    deadline = time.monotonic() + timeout_s
    port = free_loopback_port()
    viewer = subprocess.Popen(
        [rerun_cli(), "--headless", "--hide-welcome-screen", "--window-size", size]
        + ["--bind", "127.0.0.1", "--port", str(port)],
        stdin=subprocess.DEVNULL,
        stdout=subprocess.DEVNULL,
        stderr=subprocess.DEVNULL,
        start_new_session=True,
    )
    try:
        client = _connect(Viewer, f"rerun+http://127.0.0.1:{port}/relay", deadline)
        client.open(str(Path(rrd).resolve()))
        while client.get_state().loading:
            _check(deadline, "the recording to load")
            time.sleep(0.1)
        client.set_time(TIMELINE, play_state="following")  # show the end of the run
        previous = b""
        while True:
            shot = client.take_screenshot()
            if shot == previous:
                break
            _check(deadline, "the views to settle")
            previous = shot
            time.sleep(SETTLE_S)
        png = Path(png)
        png.parent.mkdir(parents=True, exist_ok=True)
        png.write_bytes(shot)
        return png
    finally:
        _stop(viewer)


def _connect(client_class, url: str, deadline: float):
    while True:
        try:
            client = client_class.connect(url)
            client.get_state()
            return client
        except ConnectionError:  # the viewer is not listening yet
            _check(deadline, "the viewer to start")
            time.sleep(0.2)


def _check(deadline: float, what: str) -> None:
    if time.monotonic() > deadline:
        raise TimeoutError(f"timed out waiting for {what}")


def _stop(process: subprocess.Popen) -> None:
    """SIGTERM to the viewer's process group, SIGKILL after a grace period."""
    for sig, wait_s in ((signal.SIGTERM, 5.0), (signal.SIGKILL, 5.0)):
        if process.poll() is not None:
            return
        try:
            os.killpg(process.pid, sig)
        except ProcessLookupError:
            return
        try:
            process.wait(timeout=wait_s)
        except subprocess.TimeoutExpired:
            continue


def main(argv: list[str] | None = None) -> int:
    parser = OneLineErrorParser(prog="python -m deploy.screenshot", description=__doc__)
    parser.add_argument("rrd", type=Path, help="recording to show")
    parser.add_argument("png", type=Path, help="picture to write")
    parser.add_argument("--size", default="1600x900", help="window size, WIDTHxHEIGHT points")
    parser.add_argument("--timeout", type=seconds, default=60.0, help="give up after S seconds")
    args = parser.parse_args(argv)
    try:
        print(screenshot(args.rrd, args.png, size=args.size, timeout_s=args.timeout))
    except (TimeoutError, OSError) as exc:
        print(f"tidemark: screenshot of {args.rrd} failed: {exc}", file=sys.stderr)
        return 1
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
