"""`tidemark analyze [SCENARIO]`: the detector's performance analysis (docs/analysis.md).

For the scenario's CUSUM pair (eqs. 3–4) on its pre-filtered (eqs. 5–6) or raw samples, and
its sensor's levels and noise: the average run length to a false crossing on each surface and
the mean detection delay at a true crossing, in theory (Brook & Evans' Markov chain, and
Siegmund's approximation) beside the Monte Carlo figure from the agent's own filter code,
over a neighbourhood of the settings; then the geometry (delay × speed → how far past the
edge, and the cross-track error the improved law can reach) beside a run of the scenario.
Writes analysis.md and its plots into `--out` (or the Markdown to `--doc`). A bad option or
scenario is one line on stderr and exit code 2."""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from deploy.batch_options import UsageError, positive, usage_failure

EXIT_OK = 0
PROG = "tidemark analyze"
QUICK = {"h_factors": (0.5, 1.0, 2.0), "run_s": 20.0}


def configure(parser: argparse.ArgumentParser) -> None:
    parser.add_argument(
        "scenario",
        nargs="?",
        metavar="SCENARIO",
        help="the scenario whose detector and sensor are analysed (default: default.toml)",
    )
    parser.add_argument("--out", default="analysis", metavar="DIR", help="output folder")
    parser.add_argument(
        "--doc", metavar="FILE", help="write the Markdown here (default: DIR/analysis.md)"
    )
    parser.add_argument(
        "--set",
        action="append",
        default=[],
        metavar="KEY=VALUE",
        help="override a scenario key (repeatable), e.g. agent.flip_threshold=150",
    )
    parser.add_argument(
        "--settings",
        default="neighbourhood",
        choices=("neighbourhood", "scenario"),
        help="the scenario's settings and one step either side of each (default), or its own",
    )
    parser.add_argument(
        "--mc-budget",
        default="4e6",
        metavar="N",
        help="stream-samples each Monte Carlo figure may take (default %(default)s)",
    )
    parser.add_argument("--seed", default="0", metavar="N", help="Monte Carlo seed (default 0)")
    parser.add_argument(
        "--quick",
        action="store_true",
        help="a first look in seconds: the scenario's own settings, three flip thresholds on "
        "the curves, a small Monte Carlo budget and a 20 s run",
    )


def run(args: argparse.Namespace) -> int:
    from deploy.analyze_report import write_analysis
    from scenario.model import load_scenario
    from tidemark.scenario_error import ScenarioError

    try:
        budget = 2e5 if args.quick else positive("--mc-budget", args.mc_budget)
        seed = int(positive("--seed", args.seed, integer=True, zero=True))
        path = args.scenario or str(Path(__file__).parent / "scenarios" / "default.toml")
        scenario = load_scenario(path, args.set)
        inputs = detector_inputs(scenario, path)
    except (UsageError, ScenarioError) as error:
        return usage_failure(PROG, str(error))
    out = Path(args.out)
    doc = Path(args.doc) if args.doc else out / "analysis.md"
    write_analysis(
        scenario,
        inputs,
        out,
        doc,
        seed=seed,
        mc_samples=budget,
        around=args.settings == "neighbourhood" and not args.quick,
        **(QUICK if args.quick else {}),
        progress=lambda text: print(text, file=sys.stderr),
    )
    print(f"wrote {doc} and its plots in {out}")
    return EXIT_OK


def detector_inputs(scenario, path: str):
    """The scenario's detector, surface levels, noise and steering, for `analysis`;
    UsageError where the analysis does not apply."""
    from analysis.cusum_chain import Detector
    from analysis.detector_table import Levels
    from analysis.monte_carlo import Noise
    from deploy.analyze_report import Inputs
    from scenario.agent_build import build_agent

    params = build_agent(scenario)
    if params.decision != "cusum":
        raise UsageError(
            f'{path}: agent.decision: expected "cusum" (the analysis is of eqs. 3-4), '
            f"got {params.decision!r}"
        )
    sensor = scenario.sensor
    return Inputs(
        detector=Detector(
            threshold_b=params.threshold_b,
            drift_up=params.drift_up,
            drift_low=params.drift_low,
            flip_threshold=params.flip_threshold,
            gain=params.gain if params.prefilter else None,
        ),
        levels=Levels(black=sensor.adc.black, teal=sensor.adc.teal, grey=sensor.adc.grey),
        noise=Noise(sensor.noise_std, sensor.spike_prob, sensor.spike_amplitude),
        params=params,
    )
