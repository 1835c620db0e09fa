"""`tidemark status`: which part sent a key, the order parts are listed in, and the table."""

from __future__ import annotations

from deploy.status import PartStatus, format_table, sender_of
from schemas import keys


def test_each_key_names_its_sender():
    root = f"{keys.ROOT}/f"
    assert sender_of(f"{root}/car/3/{keys.SENSOR}", "f") == "world"
    assert sender_of(f"{root}/car/3/{keys.SENSOR}", "f", samples_from="bridge") == "bridge"
    assert sender_of(f"{root}/car/3/command", "f") == "car/3"
    assert sender_of(f"{root}/truth", "f") == "world"
    assert sender_of(f"{root}/clock", "f") == "world"
    assert sender_of(f"{root}/camera", "f") == "station"
    assert sender_of(f"{root}/estop", "f") is None
    assert sender_of(f"{keys.ROOT}/other/truth", "f") is None


def test_the_table_lists_every_part_with_its_figures():
    parts = [
        PartStatus("station", True, 30.04, 12.5),
        PartStatus("world", True, 250.0, 12.52),
        PartStatus("car/2", True, 55.55, None),
        PartStatus("car/10", False, 0.0, 3.0),
    ]
    lines = format_table("demo", parts).splitlines()
    assert lines[0] == "fleet demo: 3 live parts"
    assert lines[1].split() == ["part", "alive", "msgs/s", "sim", "time", "[s]"]
    rows = [line.split() for line in lines[2:]]
    assert rows == [
        ["station", "yes", "30.0", "12.50"],
        ["world", "yes", "250.0", "12.52"],
        ["car/2", "yes", "55.5", "-"],
        ["car/10", "no", "0.0", "3.00"],
    ]
    widths = {len(line) for line in lines[1:]}
    assert len(widths) == 1  # columns line up
