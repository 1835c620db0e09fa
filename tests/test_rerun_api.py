"""Every Rerun API tidemark uses, opened once: a Rerun that moved fails here, by name.

Rerun renames and removes things between minor versions (0.46 took `play_state` out of
`TimePanel`, 0.47 renamed `GrpcServerSink` to `RelayServerSink`). The lock pins one version
(docs/dependencies.md); this file is the one place that says which calls the project makes, so
an upgrade that breaks one fails a single test naming the call and the installed version, not
every recording test with a traceback each.
"""

import inspect
import tomllib
from importlib import metadata
from pathlib import Path

import numpy as np
import pytest
import rerun as rr
import rerun.blueprint as rrb
from rerun.chunk import RrdReader

from sim_world.recording_blueprint import recording_blueprint

RERUN = f"rerun-sdk {metadata.version('rerun-sdk')}"

# A deprecated name works today and is gone in a later minor: the upgrade that deprecates it
# fails here, while the old spelling still runs.
pytestmark = pytest.mark.filterwarnings("error::DeprecationWarning")
PYPROJECT = Path(__file__).resolve().parents[1] / "pyproject.toml"

# (the call, as written in tidemark; the keyword arguments tidemark passes to it)
CALLS = [
    ("rr.RecordingStream", ["application_id", "recording_id"]),
    ("rr.RelayServerSink", ["bind_ip", "port", "server_memory_limit"]),
    ("rr.FileSink", ["path"]),
    ("rr.RecordingStream.set_sinks", []),
    ("rr.RecordingStream.save", ["path"]),
    ("rr.RecordingStream.send_blueprint", []),
    ("rr.RecordingStream.send_recording_name", []),
    ("rr.RecordingStream.send_columns", ["indexes", "columns"]),
    ("rr.TimeColumn", ["sequence", "duration"]),
    ("rr.Transform3D", ["scale"]),
    ("rr.LineStrips2D", ["radii", "colors", "draw_order"]),
    ("rr.LineStrips2D.from_fields", ["radii", "colors", "draw_order"]),
    ("rr.LineStrips2D.columns", ["strips"]),
    ("rr.Points2D.from_fields", ["radii", "colors", "labels", "show_labels", "draw_order"]),
    ("rr.Points2D.columns", ["positions"]),
    ("rr.Arrows2D.from_fields", ["radii", "colors", "draw_order"]),
    ("rr.Arrows2D.columns", ["origins", "vectors"]),
    ("rr.SeriesLines", ["names", "colors", "widths"]),
    ("rr.SeriesPoints", ["names", "colors", "markers", "marker_sizes"]),
    ("rr.Scalars.columns", ["scalars"]),
    ("rr.TextLog.columns", ["text", "level"]),
    ("rr.ComponentColumnList.partition", []),
    ("rrb.Blueprint", []),
    ("rrb.Spatial2DView", ["name", "origin", "contents", "background", "visual_bounds"]),
    ("rrb.VisualBounds2D", ["x_range", "y_range"]),
    ("rrb.TimeSeriesView", ["name", "origin", "contents", "time_ranges", "axis_y"]),
    ("rrb.TextLogView", ["name", "origin"]),
    ("rrb.ScalarAxis", ["range"]),
    ("rrb.VisibleTimeRange", ["start", "end"]),
    ("rrb.TimeRangeBoundary.cursor_relative", ["seconds"]),
    ("rrb.Horizontal", ["column_shares"]),
    ("rrb.Vertical", ["row_shares"]),
    ("rrb.Tabs", ["name"]),
    ("rrb.BlueprintPanel", ["state"]),
    ("rrb.SelectionPanel", ["state"]),
    ("rrb.TimePanel", ["timeline", "state"]),
    ("rr.Viewer.connect", ["url"]),
    ("rr.Viewer.open", []),
    ("rr.Viewer.get_state", []),
    ("rr.Viewer.set_time", ["play_state"]),
    ("rr.Viewer.take_screenshot", []),
    ("RrdReader", []),
]


def test_the_installed_rerun_is_in_the_range_pyproject_names():
    """`pyproject.toml` bounds rerun-sdk to the minor the code was written against."""
    from packaging.specifiers import SpecifierSet

    wanted = tomllib.loads(PYPROJECT.read_text())["project"]["dependencies"]
    (spec,) = [d.removeprefix("rerun-sdk") for d in wanted if d.startswith("rerun-sdk")]
    assert metadata.version("rerun-sdk") in SpecifierSet(spec), (
        f"{RERUN} is installed, tidemark is written against rerun-sdk{spec}: install from the "
        "lock (make test) or see docs/dependencies.md"
    )


MODULES = {"rr": rr, "rrb": rrb, "RrdReader": RrdReader}


def _resolve(name: str):
    head, *rest = name.split(".")
    target = MODULES[head]
    for i, attribute in enumerate(rest):
        if not hasattr(target, attribute):
            pytest.fail(f"{RERUN} has no {'.'.join([head, *rest[: i + 1]])}")
        target = getattr(target, attribute)
    return target


@pytest.mark.parametrize(("name", "keywords"), CALLS, ids=[name for name, _ in CALLS])
def test_each_rerun_call_takes_the_keywords_tidemark_passes(name, keywords):
    parameters = inspect.signature(_resolve(name)).parameters
    takes_any = any(p.kind is inspect.Parameter.VAR_KEYWORD for p in parameters.values())
    missing = [k for k in keywords if k not in parameters and not takes_any]
    assert not missing, f"{RERUN}: {name} no longer takes {missing}"


def test_a_recording_with_every_archetype_and_the_blueprint_reads_back(tmp_path):
    """The archetypes and the blueprint of a run, logged in strict mode and read back."""
    path = tmp_path / "api.rrd"
    rr.set_strict_mode(True)
    try:
        rec = rr.RecordingStream("tidemark_api_check", recording_id="api")
        rec.save(path)
        rec.send_recording_name("api check")
        rec.send_blueprint(
            recording_blueprint([1, 2], (-1.0, 1.0), (-0.6, 0.6), gap_paths=["convoy/gap/1_2"])
        )
        rec.send_blueprint(recording_blueprint([1, 2, 3, 4, 5], (-1.0, 1.0), (-0.6, 0.6)))
        rec.log("world", rr.Transform3D(scale=[1.0, -1.0, 1.0]), static=True)
        strip = rr.LineStrips2D([[[0.0, 0.0], [1.0, 0.0]]], radii=0.01, colors=[(0, 0, 0)])
        rec.log("world/boundary", strip, static=True)
        rec.log("cars/1/speed", rr.SeriesLines(names=["speed"], widths=[1.5]), static=True)
        rec.log("cars/1/sensor/raw", rr.SeriesPoints(names=["raw"], marker_sizes=[1.0]))
        n = 5
        index = [
            rr.TimeColumn("tick", sequence=np.arange(n)),
            rr.TimeColumn("sim_time", duration=np.arange(n) * 0.02),
        ]
        xy = np.zeros((n, 2))
        rec.send_columns("cars/1/speed", index, rr.Scalars.columns(scalars=np.ones(n)))
        rec.send_columns(
            "world/cars/1",
            index,
            [*rr.Points2D.columns(positions=xy), *rr.Arrows2D.columns(origins=xy, vectors=xy)],
        )
        rec.send_columns(
            "events/1", index, rr.TextLog.columns(text=["crossing"] * n, level=["INFO"] * n)
        )
        rec.flush()
        rec.disconnect()
    finally:
        rr.set_strict_mode(False)
    store = RrdReader(path).stream().collect()
    paths = {str(p) for p in store.schema().entity_paths()}
    assert {"/cars/1/speed", "/world/cars/1", "/events/1"} <= paths, (RERUN, paths)
    assert RrdReader(path).blueprints(), f"{RERUN}: the blueprint did not reach the file"
