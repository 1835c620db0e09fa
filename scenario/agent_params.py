"""The parameters of one car's on-board algorithm (filled from the scenario's [agent] table)."""

from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class AgentParams:
    """Boundary following on board a car; units in the names, ADC counts for sensor levels."""

    speed_mps: float = 0.30
    controller: str = "improved"
    """"improved" (eq. 2) or "bang-bang" (eq. 1)."""
    decision: str = "cusum"
    """"cusum" (eqs. 3–4) or "threshold" (z against B alone)."""
    prefilter: bool = True
    gain: float = 0.7
    threshold_b: float = 525.0
    drift_up: float = 60.0
    drift_low: float = 100.0
    flip_threshold: float = 100.0
    theta_ref_rad: float = np.deg2rad(15.0)
    theta_ref_map_rad: float = np.deg2rad(10.0)
    """θ_ref where the fleet's estimate gives the bend ahead (`map_curvature_1_m`): θ_ref leaves
    room for the lag of the car's own chords at a bend, which the estimate does not have."""
    turn_rate_rad_s: float = 2.0
    """ω: the arc's turning rate."""
    control_hz: float = 2.0
    """Rate of the slow loop, which checks whether the car is lost; steering acts at the
    sample that detects a crossing."""
    step_rate_rad_s: float = 10.0
    """Turn rate at which the heading step of eq. 2 is executed."""
    max_step_rad: float = np.deg2rad(60.0)
    sample_period_s: float = 0.02
    detection_delay_samples: float | None = None
    """Samples from a true crossing to its detection; None derives it from the filter design."""
    lost_after_s: float | None = None
    """No crossing for this long means lost; None: three quarters of a circle of the arc."""
    recovery_radius_growth: float = 1.3
    """Each unsuccessful search circle is this much wider than the last."""
    recovery_arrive_m: float = 0.03
    recovery_lead_m: float = 0.15
    """Homing after a lost event steers for the seen boundary point nearest the car, aimed
    this far ahead of the car's foot on the boundary's line there, so that it meets the
    edge along it (vehicle_agent/seen_boundary.py) [m]."""
    circling_window_turns: float = 3.0
    """The circling check looks back over this many circles of eq. 1's arc of path
    (vehicle_agent/circling.py)."""
    circling_share: float = 0.65
    """... and declares the car lost where the path turned more than this share of eq. 1's
    ω/v per metre over it (a feasible bend asks at most 0.5); 0: no circling check."""
    camera_max_age_s: float = 0.5
    """Homing trusts the camera's pose of the car only this long after its capture [s]."""
    recovery_confirm_s: float = 0.12
    """A crossing ends a recovery once the new side has held this long; a flip back sooner
    is a blip of noise on asphalt, and the search goes on [s]."""
    resume_approach_black_rad: float = np.deg2rad(30.0)
    """After a gap in which the car drove blind, a car on the black side heads for its estimate
    of the edge at this angle to it: shallow enough to turn within the teal strip beyond
    (vehicle_agent/resume.py)."""
    resume_approach_teal_rad: float = np.deg2rad(45.0)
    """... and a car on the teal side at this angle (beyond black is asphalt, which reads
    black too)."""
    resume_gain_1_s: float = 6.0
    """... steering ω = gain × its heading error [1/s]."""
    resume_margin_m: float = 0.10
    """... for as far as the edge estimate lies on that heading and this much further; then
    eq. 1's arc (the estimate was wrong) [m]."""
    resume_look_samples: int = 20
    """... but first it stands and reads the surface under it for this many samples: teal,
    black or grey asphalt (`level_*`) tell its side where dead reckoning cannot [count ≥ 1]."""
    acquire_radius_m: float = 0.5
    """A car set down off the tape searches out along its heading this far, then round the
    point it was set down at, at this radius (vehicle_agent/acquisition.py) [m]."""
    acquire_pitch_m: float = 0.55
    """... the search radius grows this much each turn: a boundary within 1.05 m is met in
    the first turn [m]."""
    acquire_again_radius_m: float = 0.3
    """A search that starts near the tape - a tracking car found off the strip
    (`grey_dwell_arcs`), a car turned back that met no teal, a reversal that met no edge - has
    this leg and first radius instead, the spiral growing as above; at the search's speed the
    tightest circle is 0.24 m (docs/acquisition.md) [m]."""
    acquire_speed_mps: float = 0.48
    """... at this speed (the paper's faster one) when it is above the car's setpoint: a
    boundary 1 m away in an unknown direction is 5-6 m of search path (docs/acquisition.md)
    [m/s]."""
    acquire_gain_1_s: float = 4.0
    """... steering ω = gain × its heading error, on the search and turning back [1/s]."""
    acquire_min_teal_samples: int = 4
    """... a first teal that flips back sooner is a blip of noise on the asphalt."""
    acquire_back_m: float = 0.4
    """... a car turned round on the inner asphalt that meets no teal within this much path
    was wrong, and searches round where it is [m]."""
    tape_width_m: float = 0.05
    """... the teal strip's width: the time a car took over it tells the angle it crossed at
    [m]."""
    acquire_hold_m: float = 0.3
    """... after the turn at that first crossing the car holds straight on this far [m]."""
    acquire_out_rad: float = np.deg2rad(30.0)
    """... and the turn there leaves it heading back at this angle to the edge [rad]."""
    either_sense: bool = True
    """A car set down off the tape that meets the edge going clockwise on its search tracks it
    clockwise (vehicle_agent/sense.py), instead of turning round; off for a convoy, whose cars
    share one sense."""
    level_black: float = 250.0
    """The black strip's reading, for the asphalt test (vehicle_agent/asphalt_level.py) [counts]."""
    level_grey: float = 400.0
    """... and the grey asphalt's [counts]."""
    level_teal: float = 800.0
    """... and the teal strip's: a first teal must read above halfway between grey and teal
    [counts]."""
    level_clip: float = 300.0
    """... the most one sample's distance from halfway between them weighs [counts]."""
    level_h: float = 450.0
    """... before the first crossing it decides grey once its sum passes this [counts]."""
    level_max_samples: int = 20
    """... beyond the first teal it reads as many samples as the strip took, 8 to this many."""
    level_margin: float = 40.0
    """... beyond the first teal the car takes the surface for grey unless it reads this much
    darker than what it came from (a car taken back needlessly costs a turn; one left on the
    inner asphalt is lost) [counts]."""
    grey_dwell_arcs: float = 1.6
    """A tracking car on the black side that has read grey asphalt, by the asphalt test's
    walk weighed by path, over this many radii of eq. 1's arc (v/ω) since its last flip to
    black is off the tape, on the asphalt inside or outside it, and searches for the edge as
    from a start off the tape (vehicle_agent/acquisition.py); inf turns the check off. A car
    that holds the edge reads at most about 1.1 radii of grey between two crossings
    (docs/acquisition.md, "Off the strip while tracking") [count]."""
    turn_back_after_s: float = np.inf
    """No crossing for this long on the black side while tracking: taken for the inner asphalt,
    the car turns back as from an overrun, once per crossing (vehicle_agent/acquisition.py);
    inf (the default) turns the rule off: eq. 2's hold outlasts any fixed bound at low speed
    and at bends (docs/acquisition.md). 1.4 s is the bound for eq. 1's arc [s]."""
    max_entry_rad: float = np.deg2rad(75.0)
    """Largest entry angle the crossing turn will take back."""
    max_curvature_1_m: float = 4.0
    """Largest boundary curvature the car will follow between crossings [1/m]; tighter
    bends are left to eq. 1's arc."""
    curvature_smoothing: float = 0.3
    max_chord_m: float = 0.5
    """A longer chord between two crossings says nothing of the edge's direction [m]."""
    hold_chords: float = 1.0
    hold_margin_m: float = 0.02
    """After eq. 2's turn the car holds the boundary's estimated curvature for `hold_chords`
    times the last chord plus this margin; if no crossing came by then, eq. 1's arc [m]."""
    hold_bias_fraction: float = 0.2
    """While holding, this fraction of the arc's turn rate bends the car toward the edge."""
    max_turn_rate_rad_s: float = 5.0
    """The car's tightest turn at the nominal speed (tidemark uses 95 % of v·tan(δ_max)/L)."""
    turn_slew_rad_s2: float = 75.0
    """How fast the car's turn rate can change: v·δ̇_max/L (the steering servo's rate)."""
    contrast: float = 275.0
    """Expected distance of either tape's reading from B [ADC counts], for the delay estimate."""
    # What the car steers by between crossings (docs/algorithm.md §3, "The hold").
    hold: str = "curvature"
    """"curvature": the estimated curvature, trusted less as the next crossing grows overdue,
    then eq. 1's arc; "edge-model": the circle through the last crossing point, bent while no
    crossing says otherwise (vehicle_agent/edge_model.py)."""
    heading_gain_1_s: float = 10.0
    """With the edge-model hold: turn rate per radian of heading error [1/s]."""

    def __post_init__(self):
        if self.controller not in ("improved", "bang-bang"):
            raise ValueError(
                f"controller: expected 'improved' or 'bang-bang', got {self.controller!r}"
            )
        if self.hold not in ("curvature", "edge-model"):
            raise ValueError(f"hold: expected 'curvature' or 'edge-model', got {self.hold!r}")
        if self.decision not in ("cusum", "threshold"):
            raise ValueError(f"decision: expected 'cusum' or 'threshold', got {self.decision!r}")
        for name in (
            "speed_mps",
            "gain",
            "flip_threshold",
            "theta_ref_rad",
            "turn_rate_rad_s",
            "control_hz",
            "step_rate_rad_s",
            "sample_period_s",
            "max_turn_rate_rad_s",
            "turn_slew_rad_s2",
            "heading_gain_1_s",
            "circling_window_turns",
        ):
            value = getattr(self, name)
            if not (np.isfinite(value) and value > 0):
                raise ValueError(f"{name}: expected a finite number > 0, got {value!r}")
        if self.gain > 1:
            raise ValueError(f"gain: expected 0 < gain ≤ 1, got {self.gain!r}")
        if not (np.isfinite(self.circling_share) and self.circling_share >= 0):
            raise ValueError(
                f"circling_share: expected a finite number ≥ 0, got {self.circling_share!r}"
            )
        if self.resume_look_samples < 1:
            raise ValueError(
                f"resume_look_samples: expected an integer ≥ 1, got {self.resume_look_samples!r}"
            )

    @property
    def lost_after(self) -> float:
        if self.lost_after_s is not None:
            return self.lost_after_s
        return 0.75 * 2.0 * np.pi / self.turn_rate_rad_s

    @property
    def delay_samples(self) -> float:
        """Expected samples from a true crossing to its detection (noise-free reading).

        A crossing falls on average half a sample before the first sample on the new side;
        the pre-filter and the CUSUM then need as many samples as it takes the filtered step
        from B − contrast to B + contrast to push U past the flip threshold.
        """
        if self.detection_delay_samples is not None:
            return self.detection_delay_samples
        z_hat = self.threshold_b - self.contrast
        target = self.threshold_b + self.contrast
        upper = 0.0
        for k in range(1, 200):
            z_hat = z_hat + self.gain * (target - z_hat) if self.prefilter else target
            if self.decision == "threshold":
                if z_hat > self.threshold_b:
                    return k - 0.5
                continue
            upper = max(0.0, z_hat - self.threshold_b - self.drift_up + upper)
            if upper > self.flip_threshold:
                return k - 0.5
        return 199.5
