"""The few lines ``tidemark run`` prints at the end of a run, from its metrics."""

from collections.abc import Mapping
from pathlib import Path
from typing import Any


def format_summary(metrics: Mapping[str, Any], out_dir: Path) -> str:
    """A few lines for the terminal: per car laps, RMS cross-track error, lost events; per
    convoy pair its gap statistics, and the closest two cars.

    Accepts per-car metrics under ``"cars"`` (or ``"per_car"``) either as a mapping
    ``car id -> metrics`` or as a list of metrics each carrying ``"id"`` (or ``"car"``).
    """
    lines = [f"run written to {out_dir}"]
    for car_id, car in _per_car(metrics):
        lines.append(
            f"  car {car_id}: laps {_number(car.get('laps'))}, "
            f"rms cross-track {_number(car.get('rms_cross_track_m'), '.4f')} m, "
            f"lost events {_number(car.get('lost_events'))}"
            + (
                f"; no agent for {_number(car.get('without_agent_s'), '.1f')} s: an obstacle"
                if car.get("obstacle")
                else ""
            )
        )
    fleet = metrics.get("fleet")
    gaps = fleet.get("gaps") if isinstance(fleet, Mapping) else None
    if isinstance(gaps, Mapping):
        for pair, g in gaps.items():
            lines.append(
                f"  gap {pair.replace('_', ' -> ')}: mean {_number(g.get('mean_m'), '.3f')} m, "
                f"min {_number(g.get('min_m'), '.3f')} m, max {_number(g.get('max_m'), '.3f')} m, "
                f"in band {_number(g.get('in_band_fraction'), '.1%')}"
            )
        lines.append(f"  closest two cars: {_number(fleet.get('min_gap_m'), '.3f')} m")
    recording = out_dir / "run.rrd"
    if recording.exists():
        lines.append(f"recording: {recording}")
    return "\n".join(lines)


def _per_car(metrics: Mapping[str, Any]) -> list[tuple[Any, Mapping[str, Any]]]:
    cars = metrics.get("cars", metrics.get("per_car"))
    if isinstance(cars, Mapping):
        items = [(key, value) for key, value in cars.items() if isinstance(value, Mapping)]
        return sorted(items, key=lambda item: _sort_key(item[0]))
    if isinstance(cars, list):
        return [
            (car.get("id", car.get("car", "?")), car) for car in cars if isinstance(car, Mapping)
        ]
    return []


def _sort_key(key: Any) -> tuple[int, Any]:
    try:
        return (0, int(key))
    except (TypeError, ValueError):
        return (1, str(key))


def _number(value: Any, spec: str = "g") -> str:
    if isinstance(value, bool) or not isinstance(value, int | float):
        return "n/a" if value is None else str(value)
    return format(value, spec)
