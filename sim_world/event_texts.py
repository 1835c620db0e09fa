"""The recording's event texts (`events/<id>`), one table for every feeder of a recording:
the in-process run (deploy/run_recording.py), the world process and radio runs
(sim_world/fleet_recording.py), so that one event reads the same however the run was made."""

SIDE_NAMES = {1: "teal", -1: "black"}
"""The agent's side decision (+1, −1) by name."""

EVENT_TEXTS = {
    "lost": "no crossing for too long; searching for the tape",
    "recovered": "the tape is found again",
}
"""Text of each event kind but the crossing (`crossing_text`)."""


def crossing_text(side: int) -> str:
    """A crossing's text: the side the car now believes it is on."""
    return f"now on the {SIDE_NAMES.get(side, 'unknown')} side"
