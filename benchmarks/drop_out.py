"""`python -m benchmarks drop_out [OPTIONS]`: a convoy car's agent ends, at several times.

convoy3 (three cars on the default ellipse, the law on) runs as separate processes in lockstep
(`tidemark run --agent-outage CAR:AT`); at each time `--at` the agent of `--car` ends, its
firmware's watchdog stops the car on the tape, and the run goes on `--after` seconds. Per time:
the lost events of the cars that stayed, the closest any other car came to the one that stands
(straight line, true positions, from when it stands), and how long the car behind it in the
convoy's order (after the last, the lead, a lap on) stood still. The runs are deterministic:
the figures are of the run, not of the host. One run at a time (each is a fleet of processes).
"""

from __future__ import annotations

import argparse
import json
import subprocess
import sys
import tempfile
from pathlib import Path

import numpy as np

from benchmarks.common import machine_text

CONVOY3 = Path(__file__).resolve().parents[1] / "deploy" / "scenarios" / "convoy3.toml"
RUN_TIMEOUT_S = 300.0


def one(car: int, at_s: float, after_s: float, folder: Path) -> dict:
    """One run's figures (module docstring)."""
    from scenario.model import convoy_order, load_scenario

    out = folder / f"car{car}_at{at_s:g}"
    command = [sys.executable, "-m", "deploy.cli", "run", str(CONVOY3), "--no-record"]
    command += ["--duration", f"{at_s + after_s:g}", "--tick-timeout", "0.5"]
    command += ["--agent-outage", f"{car}:{at_s:g}", "--out", str(out)]
    done = subprocess.run(command, capture_output=True, text=True, timeout=RUN_TIMEOUT_S)
    if done.returncode != 0:
        raise RuntimeError(f"{' '.join(command)}: exit {done.returncode}\n{done.stderr[-2000:]}")
    metrics = json.loads((out / "metrics.json").read_text())
    columns = np.genfromtxt(out / "trajectory.csv", delimiter=",", names=True)
    scenario = load_scenario(str(CONVOY3))
    order = convoy_order(scenario)
    stands_s = at_s + scenario.car.cmd_timeout_s + 0.5
    mine = columns[columns["car"] == car]
    stands = mine["t"] >= stands_s
    others = [c for c in order if c != car]
    closest = np.inf
    for other in others:
        theirs = columns[columns["car"] == other]
        n = min(len(mine), len(theirs))
        d = np.hypot(mine["x"][:n] - theirs["x"][:n], mine["y"][:n] - theirs["y"][:n])
        closest = min(closest, float(np.min(d[stands[:n]])))
    index = order.index(car)
    behind = order[(index + 1) % len(order)]
    theirs = columns[columns["car"] == behind]
    step_s = float(np.median(np.diff(theirs["t"])))
    still_s = float(np.sum((theirs["t"] >= stands_s) & (theirs["speed"] == 0.0))) * step_s
    return {
        "lost": {c: metrics["cars"][str(c)]["lost_events"] for c in others},
        "closest_m": closest,
        "behind": behind,
        "behind_still_s": still_s,
        "standing_s": at_s + after_s - stands_s,
    }


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="python -m benchmarks drop_out", description=__doc__)
    parser.add_argument("--car", type=int, default=2, help="whose agent ends (default 2)")
    parser.add_argument(
        "--at", default="5,11,17,23,29,35,41", help="when its agent ends [s] (default 5..41)"
    )
    parser.add_argument("--after", type=float, default=30.0, help="run on this long [s] (30)")
    args = parser.parse_args(argv)
    times = [float(x) for x in args.at.split(",")]
    print(machine_text())
    print(
        f"\nconvoy3 as processes, lockstep: car {args.car}'s agent ends, the run goes on "
        f"{args.after:g} s"
    )
    print(
        f"  {'ends at':>7}  {'lost (cars that stayed)':>24}  {'closest to it':>13}  "
        f"{'car behind still':>16}"
    )
    with tempfile.TemporaryDirectory(prefix="drop-out-") as folder:
        rows = [one(args.car, at_s, args.after, Path(folder)) for at_s in times]
    for at_s, r in zip(times, rows, strict=True):
        lost = ", ".join(f"car {c}: {n}" for c, n in r["lost"].items())
        still = f"{r['behind_still_s']:.1f} of {r['standing_s']:.1f} s"
        print(f"  {at_s:>6g}s  {lost:>24}  {100 * r['closest_m']:>10.1f} cm  {still:>16}")
    closest = min(r["closest_m"] for r in rows)
    lost = sum(n for r in rows for n in r["lost"].values())
    print(f"  all: {lost} lost events; closest {100 * closest:.1f} cm")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
