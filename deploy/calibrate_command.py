"""`tidemark calibrate SAMPLES.csv [--scenario SCENARIO]`: each car's surface levels, noise
and spike rate from a recorded run, and the CUSUM settings they call for (docs/analysis.md,
"Calibration from data").

SAMPLES is a run's trajectory.csv, or any CSV with the columns `car`, `z_raw`, `x` and `y`:
each raw sample with the car's position when it was taken (the true one in a simulated run);
or a run's `run.rrd` — a radio run of real cars included — whose agents' raw samples are placed
by the overhead camera's poses of the car, interpolated (`deploy.calibrate_inputs`); the default
margin then adds three times the camera's position noise. The scenario gives the tape's
geometry (its boundary, strip widths),
the nominal levels and the detector to start from. Prints a table per car, then the proposal
as a scenario fragment with each car's expected run lengths; `--json FILE` writes all of it.
A bad option, file or column is one line on stderr and exit code 2."""

from __future__ import annotations

import argparse
import json
import math
import sys
from pathlib import Path

import numpy as np

from deploy.batch_options import UsageError, positive, usage_failure
from deploy.calibrate_inputs import read_samples

EXIT_OK = 0
EXIT_FAILED = 1
PROG = "tidemark calibrate"


def configure(parser: argparse.ArgumentParser) -> None:
    parser.add_argument(
        "samples", metavar="SAMPLES", help="trajectory.csv (or a CSV in its columns), or run.rrd"
    )
    parser.add_argument("--scenario", metavar="FILE", help="the run's scenario (default.toml)")
    parser.add_argument("--set", action="append", default=[], metavar="KEY=VALUE")
    parser.add_argument(
        "--margin",
        metavar="M",
        help="leave out samples this close to a strip's border [m] (default: the footprint's "
        "radius + 1.5 mm, and three times the camera's noise for a run.rrd)",
    )
    parser.add_argument(
        "--false-per-min",
        default="1",
        metavar="R",
        help="false crossings a car may make a minute on either strip (default %(default)s)",
    )
    parser.add_argument("--json", metavar="FILE", help="also write the results as JSON")


def run(args: argparse.Namespace) -> int:
    from deploy.analyze_command import detector_inputs
    from scenario.model import load_scenario
    from sim_world.build import build_surface
    from tidemark.scenario_error import ScenarioError

    try:
        per_min = positive("--false-per-min", args.false_per_min)
        path = args.scenario or str(Path(__file__).parent / "scenarios" / "default.toml")
        scenario = load_scenario(path, args.set)
        inputs = detector_inputs(scenario, path)
        samples_path = Path(args.samples)
        margin_m = (
            default_margin_m(scenario, camera=samples_path.suffix == ".rrd")
            if args.margin is None
            else positive("--margin", args.margin, zero=True)
        )
        samples = read_samples(samples_path)
    except (UsageError, ScenarioError) as error:
        return usage_failure(PROG, str(error))
    surface = build_surface(scenario)
    try:
        result = calibrate(samples, surface, inputs, margin_m, per_min, scenario.sensor)
    except ValueError as error:  # the samples say what no setting can meet
        print(f"{PROG}: {' '.join(str(error).split())}", file=sys.stderr)
        return EXIT_FAILED
    print(report_text(result))
    if args.json:
        Path(args.json).write_text(json.dumps(result, indent=2, default=_plain) + "\n")
    return EXIT_OK


def default_margin_m(scenario, camera: bool) -> float:
    """The footprint's radius and 1.5 mm, and three times the camera's position noise when the
    positions are the camera's [m]."""
    margin_m = 0.5 * scenario.sensor.footprint_diameter_m + 0.0015
    return margin_m + (3.0 * scenario.camera.noise_std_m if camera else 0.0)


def calibrate(samples, surface, inputs, margin_m: float, per_min: float, sensor) -> dict:
    """Fit every car, propose the fleet's settings; the results as plain data."""
    from analysis.level_fit import fit_levels, surface_labels
    from analysis.proposal import car_calibration, propose

    fits = {}
    for car, columns in sorted(samples.items()):
        xy = np.stack([columns["x"], columns["y"]], axis=-1)
        labels = surface_labels(
            surface.signed_distance_m(xy), surface.black_width_m, surface.teal_width_m, margin_m
        )
        fits[car] = fit_levels(columns["z_raw"], labels, sensor.spike_amplitude)
    rate_hz = 1.0 / inputs.params.sample_period_s
    target = rate_hz * 60.0 / per_min
    proposal = propose(fits, inputs.detector, inputs.levels, target)
    cars = {}
    for car, fit in fits.items():
        try:
            gain, offset = car_calibration(fit, inputs.levels)
        except ValueError:
            gain = offset = math.nan
        cars[car] = {
            "levels": fit.levels,
            "std_error": {s: fit.std_error(s) for s in fit.levels},
            "samples": fit.samples,
            "noise_std": fit.noise_std,
            "spike_prob": fit.spike_prob,
            "spike_prob_std_error": fit.spike_prob_std_error,
            "spike_amplitude": fit.spike_amplitude,
            "adc_gain": gain,
            "adc_offset": offset,
            "expected_arl_samples": proposal.arl[car],
            "expected_delay_samples": proposal.delay[car],
        }
    d = proposal.detector
    return {
        "margin_m": margin_m,
        "target_arl_samples": target,
        "agent": {
            "threshold_b": d.threshold_b,
            "drift_up": d.drift_up,
            "drift_low": d.drift_low,
            "flip_threshold": d.flip_threshold,
        },
        "set_by": {"car": proposal.worst[0], "case": proposal.worst[1]},
        "cars": cars,
    }


def _plain(value):
    return float(value)


def report_text(result: dict) -> str:
    lines = [f"samples kept {1000 * result['margin_m']:.1f} mm or more from a strip's border"]
    lines.append(
        f"{'car':>4}  {'black':>14}  {'grey':>14}  {'teal':>14}  {'noise':>6}  {'spikes':>13}"
        f"  {'gain':>6}  {'offset':>7}"
    )
    for car, c in result["cars"].items():
        cells = []
        for s in ("black", "grey", "teal"):
            v, e = c["levels"][s], c["std_error"][s]
            cells.append(f"{'not seen':>14}" if math.isnan(v) else f"{v:8.1f} ± {e:4.1f}")
        lines.append(
            f"{car:>4}  {'  '.join(cells)}  {c['noise_std']:6.1f}  "
            f"{c['spike_prob']:5.3f} ± {c['spike_prob_std_error']:5.3f}  "
            f"{c['adc_gain']:6.3f}  {c['adc_offset']:7.1f}"
        )
    a = result["agent"]
    lines += [
        "",
        f"# tidemark calibrate: at most one false crossing per {result['target_arl_samples']:.0f} "
        f"samples on a strip (set by car {result['set_by']['car']}, {result['set_by']['case']})",
        "[agent]",
        *(f"{k} = {v:g}" for k, v in a.items()),
        "",
    ]
    for car, c in result["cars"].items():
        lines += ["[[cars]]", f"id = {car}"]
        if math.isfinite(c["adc_gain"]):
            lines += [f"adc_gain = {c['adc_gain']:.4f}", f"adc_offset = {c['adc_offset']:.2f}"]
        expected = ", ".join(f"{case} {v:,.0f}" for case, v in c["expected_arl_samples"].items())
        delays = ", ".join(f"{case} {v:.2f}" for case, v in c["expected_delay_samples"].items())
        lines.append(f"# expected samples to a false crossing: {expected}")
        if delays:
            lines.append(f"# expected delay [samples]: {delays}")
        lines.append("")
    return "\n".join(lines)
