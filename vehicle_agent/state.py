"""The on-board state of each car and the parameters, as numpy records the compiled step reads.

One record per car holds every filter, decision and steering variable by name (units in the
names); the parameters are one record too, built from `AgentParams`.
"""

import numpy as np

from scenario.agent_params import AgentParams
from vehicle_agent.circling import RING as CIRCLING_RING

IMPROVED = 0
BANG_BANG = 1
CUSUM = 0
THRESHOLD = 1

HOLD_CURVATURE = 0
HOLD_EDGE_MODEL = 1

HISTORY = 32
"""Samples of dead-reckoned path kept to look back a detection delay."""

CAR_STATE = np.dtype(
    [
        ("started", np.bool_),
        ("sense", np.float64),  # +1: tracks counter-clockwise; −1: clockwise, in a mirrored frame
        ("z_hat", np.float64),  # pre-filter state ẑ [counts]
        ("upper", np.float64),  # U (eq. 3) [counts]
        ("lower", np.float64),  # L (eq. 4) [counts]
        ("flip_margin", np.float64),  # how far the deciding sum passed h at the last flip [counts]
        ("side", np.int64),  # +1 teal, −1 black, 0 unknown
        ("mode", np.int64),  # TRACKING or RECOVERING
        ("last_cross_t_s", np.float64),
        ("still_s", np.float64),  # time not driven since the last crossing (slower: in part)
        ("next_control_t_s", np.float64),  # next tick of the slow loop
        ("speed_mps", np.float64),
        ("turn_cmd_rad_s", np.float64),
        ("step_left_rad", np.float64),  # what is left of eq. 2's turn
        ("hold_curvature_1_m", np.float64),  # the boundary's curvature the hold follows
        ("hold_from_m", np.float64),
        ("hold_until_m", np.float64),
        # dead reckoning: ring buffer index (the rows live in a separate array)
        ("k", np.int64),
        # boundary direction and curvature from the last crossings (path frame)
        ("point_x_m", np.float64),
        ("point_y_m", np.float64),
        ("chord_rad", np.float64),
        ("mid_x_m", np.float64),
        ("mid_y_m", np.float64),
        ("curvature_1_m", np.float64),
        ("last_chord_m", np.float64),
        ("map_curvature_1_m", np.float64),  # the fleet estimate's, where the car is (NaN: none)
        # camera and recovery (world frame)
        ("camera_x_m", np.float64),
        ("camera_y_m", np.float64),
        ("camera_heading_rad", np.float64),
        ("camera_t_s", np.float64),  # capture time of the last pose seen
        ("fix_t_s", np.float64),  # capture time wanted for the last crossing's boundary point
        ("boundary_x_m", np.float64),
        ("boundary_y_m", np.float64),
        ("homing", np.bool_),
        ("probation_until_s", np.float64),  # a recovery is confirmed once the side holds this long
        ("pending_fix_t_s", np.float64),
        ("search_turned_rad", np.float64),
        ("search_circles", np.float64),
        # the edge model of the edge-model hold (vehicle_agent/edge_model.py; path frame)
        ("edge_x_m", np.float64),  # the last crossing point
        ("edge_y_m", np.float64),
        ("edge_dir_rad", np.float64),  # the edge's direction there
        ("edge_curvature_1_m", np.float64),
        # after a gap in which the car drove blind (vehicle_agent/resume.py)
        ("resync", np.bool_),  # the car stands and reads the surface, then decides its side
        ("look_left", np.int64),  # samples still to read standing
        ("look_n", np.int64),  # samples read
        ("look_sum", np.float64),  # their sum [counts]
        ("look_black_walk", np.float64),  # clipped sums about black|grey and grey|teal [counts]
        ("look_teal_walk", np.float64),
        ("standing_samples", np.int64),  # samples still to come that the car stood for
        ("approach_until_m", np.float64),  # heading for the edge until a crossing or here
        ("approach_rad", np.float64),  # ... at this angle to it
        ("black_held", np.bool_),  # no black reading counts before a teal one
        # taking the edge from a start off the tape (vehicle_agent/acquisition.py)
        ("acq_phase", np.int64),
        ("acq_x_m", np.float64),  # the search's centre (path frame)
        ("acq_y_m", np.float64),
        ("acq_from_m", np.float64),  # path distance where the search began
        ("acq_leg_rad", np.float64),  # the search's first leg's heading (path frame)
        ("acq_radius_m", np.float64),  # the search's first radius r0 and leg [m]
        ("acq_heading_rad", np.float64),  # heading to turn round to (path frame)
        ("acq_back_m", np.float64),  # path distance where it turned round
        ("acq_teal_samples", np.int64),  # samples on the first teal
        ("level_walk", np.float64),  # the asphalt test's sum [counts]
        ("level_samples", np.int64),
        ("acq_before", np.float64),  # mean before the first teal, as the asphalt test reads it
        ("z_ring", np.float64, (32,)),  # the last raw samples
        ("acq_turned", np.bool_),  # turned back for want of a crossing since the last one
        ("acq_give_up_m", np.float64),  # a search after circling ends here (path distance)
        ("acq_on_circle", np.bool_),  # the first teal was met on the search's circle
        ("acq_turn_done", np.bool_),  # the reversal's turn is done: straight on to the edge
        ("grey_walk_m", np.float64),  # grey read since the last flip to black, as path [m]
        ("mapped", np.bool_),  # the cars hold a closed map of the boundary (estimate, prior)
        # the boundary seen by the camera at the last crossings (vehicle_agent/seen_boundary.py)
        ("seen_x_m", np.float64, (16,)),
        ("seen_y_m", np.float64, (16,)),
        ("seen_n", np.int64),
        ("home_direction_rad", np.float64),  # the boundary's direction at the point homed to
        # the circling check's dead-reckoned headings (vehicle_agent/circling.py)
        ("circ_heading_rad", np.float64, (CIRCLING_RING,)),
        ("circ_distance_m", np.float64, (CIRCLING_RING,)),
        ("circ_n", np.int64),
        # counters
        ("samples_rejected", np.int64),
        ("crossings", np.int64),
        ("lost_events", np.int64),
        ("circling_events", np.int64),  # lost events declared by the circling check
        ("off_strip_events", np.int64),  # ... and by the grey asphalt read while tracking
        ("recoveries", np.int64),
    ]
)

SAMPLE_OUTPUT = np.dtype(
    [
        ("turn_rate_cmd", np.float64),
        ("speed_cmd", np.float64),
        ("z_filt", np.float64),
        ("upper", np.float64),
        ("lower", np.float64),
        ("side", np.int64),
        ("crossed", np.bool_),
        ("valid", np.bool_),
    ]
)

PARAMS = np.dtype(
    [
        ("controller", np.int64),
        ("speed_mps", np.float64),  # nominal speed: the turn limits below hold at it
        ("decision", np.int64),
        ("prefilter", np.bool_),
        ("gain", np.float64),
        ("threshold_b", np.float64),
        ("drift_up", np.float64),
        ("drift_low", np.float64),
        ("flip_threshold", np.float64),
        ("theta_ref_rad", np.float64),
        ("theta_ref_map_rad", np.float64),
        ("turn_rate_rad_s", np.float64),
        ("step_rate_rad_s", np.float64),
        ("max_step_rad", np.float64),
        ("max_entry_rad", np.float64),
        ("sample_period_s", np.float64),
        ("control_period_s", np.float64),
        ("delay_samples", np.float64),
        ("lost_after_s", np.float64),
        ("recovery_radius_growth", np.float64),
        ("recovery_arrive_m", np.float64),
        ("max_turn_rate_rad_s", np.float64),
        ("turn_slew_rad_s2", np.float64),
        ("max_curvature_1_m", np.float64),
        ("curvature_smoothing", np.float64),
        ("max_chord_m", np.float64),
        ("hold_chords", np.float64),
        ("hold_margin_m", np.float64),
        ("hold_bias_fraction", np.float64),
        ("recovery_confirm_s", np.float64),
        ("camera_max_age_s", np.float64),
        ("resume_approach_black_rad", np.float64),
        ("resume_approach_teal_rad", np.float64),
        ("resume_gain_1_s", np.float64),
        ("resume_margin_m", np.float64),
        ("resume_look_samples", np.int64),
        ("acquire_radius_m", np.float64),
        ("acquire_pitch_m", np.float64),
        ("acquire_again_radius_m", np.float64),
        ("acquire_speed_mps", np.float64),
        ("acquire_gain_1_s", np.float64),
        ("acquire_min_teal_samples", np.int64),
        ("acquire_back_m", np.float64),
        ("tape_width_m", np.float64),
        ("acquire_hold_m", np.float64),
        ("acquire_out_rad", np.float64),
        ("either_sense", np.bool_),
        ("level_black", np.float64),
        ("level_grey", np.float64),
        ("level_teal", np.float64),
        ("level_clip", np.float64),
        ("level_h", np.float64),
        ("level_max_samples", np.int64),
        ("level_margin", np.float64),
        ("turn_back_after_s", np.float64),
        ("grey_dwell_arcs", np.float64),
        ("recovery_lead_m", np.float64),
        ("circling_window_turns", np.float64),
        ("circling_share", np.float64),
        # what the car steers by between crossings
        ("hold", np.int64),
        ("heading_gain_1_s", np.float64),
    ]
)


def params_record(p: AgentParams) -> np.ndarray:
    """The parameters as a one-element record array."""
    if p.delay_samples > HISTORY - 2:
        raise ValueError(
            f"detection delay of {p.delay_samples} samples is longer than the "
            f"{HISTORY - 2} samples of path the car keeps; raise the pre-filter gain"
        )
    rec = np.zeros(1, dtype=PARAMS)
    values = {
        "controller": BANG_BANG if p.controller == "bang-bang" else IMPROVED,
        "decision": THRESHOLD if p.decision == "threshold" else CUSUM,
        "delay_samples": p.delay_samples,
        "lost_after_s": p.lost_after,
        "control_period_s": 1.0 / p.control_hz,
        "hold": HOLD_EDGE_MODEL if p.hold == "edge-model" else HOLD_CURVATURE,
    }
    for name in PARAMS.names:
        rec[name] = values[name] if name in values else getattr(p, name)
    return rec


def initial_state(p: AgentParams, n_cars: int) -> np.ndarray:
    st = np.zeros(n_cars, dtype=CAR_STATE)
    nan_fields = (
        "z_hat",
        "last_cross_t_s",
        "point_x_m",
        "point_y_m",
        "chord_rad",
        "mid_x_m",
        "mid_y_m",
        "last_chord_m",
        "camera_x_m",
        "camera_y_m",
        "camera_heading_rad",
        "camera_t_s",
        "fix_t_s",
        "boundary_x_m",
        "boundary_y_m",
        "probation_until_s",
        "pending_fix_t_s",
        "approach_until_m",
        "acq_x_m",
        "home_direction_rad",
        "map_curvature_1_m",
    )
    for name in nan_fields:
        st[name] = np.nan
    st["hold_until_m"] = -np.inf
    st["acq_give_up_m"] = np.inf
    st["speed_mps"] = p.speed_mps
    st["sense"] = 1.0
    return st
