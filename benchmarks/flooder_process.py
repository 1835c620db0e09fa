"""`python -m benchmarks.flooder_process SPEC`: a `tidemark.flood.Flooder` in a process of its
own, at the lowest CPU priority (nice 19), standing for a sender on another machine.

On one host a flooder shares the cores with the fleet it floods; on the wall clock the CPU its
own puts take (a core, for the flood's length) would come out of the fleet's real time and stop
its parts for as long, which a sender elsewhere on the network cannot do. At nice 19 it runs on
what the fleet leaves. What the fleet's own parts spend on the flood — the router's caps, each
part's decoding and counting — is not lowered.

SPEC is a JSON file: ``endpoint``, ``fleet``, ``payloads`` (a msgpack file of key → list
of payloads), ``flood_at_s``, ``flood_until_s`` (or null), ``timeout_s``, ``nice`` (whether
to run at nice 19: on the wall clock; under lockstep the fleet would leave it no CPU), and
for a secured fleet ``secure`` and ``identity``. It prints one JSON line: the flood's sim
start and end, its wall seconds, its wall start and end (Unix time), the puts per key; then it
keeps its session open until its standard input ends.
"""

from __future__ import annotations

import json
import os
import sys
import time
from pathlib import Path

import msgpack

from tidemark.flood import Flooder
from tidemark.secure_folder import secure_config
from tidemark.zenoh_config import client_config

NICE = 19


def main(spec_path: str) -> int:
    spec = json.loads(Path(spec_path).read_text())
    if spec["nice"]:
        os.nice(NICE)
    payloads = msgpack.unpackb(Path(spec["payloads"]).read_bytes())
    config = client_config(connect=spec["endpoint"])
    if spec.get("secure") is not None:
        secure_config(config, Path(spec["secure"]), spec["identity"])
    session = Flooder(config, spec["fleet"])
    try:
        if not session.wait_for_sim_time(spec["flood_at_s"], spec["timeout_s"]):
            print(f"the run did not reach {spec['flood_at_s']} s", file=sys.stderr)
            return 1
        started_s, started_unix_s = session.now_s(), time.time()
        took_s, sent = session.flood(payloads, until_sim_s=spec["flood_until_s"])
        ended_unix_s, ended_s = time.time(), session.now_s()
        result = {
            "flood_started_s": started_s,
            "flood_ended_s": ended_s,
            "flood_wall_s": took_s,
            "flood_started_unix_s": started_unix_s,
            "flood_ended_unix_s": ended_unix_s,
            "sent": sent,
        }
        print(json.dumps(result), flush=True)
        sys.stdin.read()  # until the caller closes it: the queued puts go out meanwhile
    finally:
        session.close()
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1]))
