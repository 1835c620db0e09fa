"""The phases of taking the edge from off the tape (`c.acq_phase`, vehicle_agent/acquisition.py):
where a car is between being set down and tracking."""

IDLE = 0
"""Not started: no crossing yet, the asphalt test running while the car reads black."""
SEARCH = 1
CROSS_TEAL = 2
"""On the first teal: the next flip to black is the edge, or the inner asphalt."""
TEST = 3
"""Just flipped to black after the first teal: black strip or grey asphalt beyond?"""
TURN_BACK = 4
"""Overran the teal strip onto the inner asphalt: turning round to cross it again."""
OVER = 5
"""Tracking (or recovering)."""
REVERSE = 6
"""Met the tape from outside on the search's circle, going against the tracking sense: turning
round counter-clockwise, out over the strip, to meet the edge the right way round."""
