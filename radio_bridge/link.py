"""Link quality per car from the sequence numbers of decoded frames: received, missed, restarts.

Serial radio links lose frames but do not reorder them, so a sequence number that moves back
means the sender started counting again (a reboot). Gaps in the SENSOR frames' sample counter
count lost IR samples, whatever the reason (lost frames, or a car that dropped samples itself).
"""

from __future__ import annotations

from radio_bridge.frames import (
    SAMPLE_COUNTER_MODULUS,
    SEQ_MODULUS,
    Direction,
    Frame,
    SensorFrame,
)


class LinkStats:
    """What arrived of one sender's frames in one direction.

    - ``received``: frames observed, duplicates excluded;
    - ``missed``: frames lost, from gaps in ``seq``: after ``last_seq``, a frame numbered
      ``last_seq + d`` (mod 2¹⁶) with 1 ≤ d < 2¹⁵ means d − 1 were lost;
    - ``duplicates``: frames with the same ``seq`` as the one before;
    - ``restarts``: jumps back by ``seq`` (d ≥ 2¹⁵): counting starts again there, nothing missed;
    - ``samples_received``, ``samples_missed``: IR samples in SENSOR frames (each once: a sample
      repeated in a later frame is not counted again), and samples skipped by jumps forward of
      ``sample_counter`` (mod 2³²);
    - ``last_seq``: ``seq`` of the latest frame, None before the first.
    """

    def __init__(self) -> None:
        self.received = 0
        self.missed = 0
        self.duplicates = 0
        self.restarts = 0
        self.samples_received = 0
        self.samples_missed = 0
        self.last_seq: int | None = None
        self._next_sample: int | None = None

    @property
    def loss_fraction(self) -> float:
        """missed / (received + missed): the share of frames lost, 0 before any [-]."""
        sent = self.received + self.missed
        return self.missed / sent if sent else 0.0

    def observe_seq(self, seq: int) -> int:
        """Count a frame numbered ``seq``; returns how many frames were lost just before it."""
        if self.last_seq is None:
            self.last_seq = seq
            self.received += 1
            return 0
        step = (seq - self.last_seq) % SEQ_MODULUS
        if step == 0:
            self.duplicates += 1
            return 0
        self.last_seq = seq
        self.received += 1
        if step >= SEQ_MODULUS // 2:
            self.restarts += 1
            self._next_sample = None
            return 0
        self.missed += step - 1
        return step - 1

    def observe_samples(self, sample_counter: int, n_samples: int) -> int:
        """Count ``n_samples`` samples from index ``sample_counter``; returns the samples skipped
        just before them (0 at the first frame, or after a jump back). Samples at the start of
        the frame that were received before (a car repeating its last frames' samples) are
        not counted again."""
        skipped = 0
        new = n_samples
        if self._next_sample is not None:
            step = (sample_counter - self._next_sample) % SAMPLE_COUNTER_MODULUS
            back = (self._next_sample - sample_counter) % SAMPLE_COUNTER_MODULUS
            if step < SAMPLE_COUNTER_MODULUS // 2:
                skipped = step
            elif back < n_samples:
                new = n_samples - back
        self.samples_received += new
        self.samples_missed += skipped
        self._next_sample = (sample_counter + n_samples) % SAMPLE_COUNTER_MODULUS
        return skipped

    def observe(self, frame: Frame) -> int:
        """Count a decoded frame (and its samples, for SENSOR); returns frames lost before it."""
        duplicate = frame.seq == self.last_seq
        lost = self.observe_seq(frame.seq)
        if isinstance(frame, SensorFrame) and not duplicate:
            self.observe_samples(frame.sample_counter, len(frame.samples_adc))
        return lost


class LinkMonitor:
    """`LinkStats` of every car heard, for frames of one direction.

    The bridge keeps one for the uplink (frames from cars); a car keeps one for the downlink
    (a broadcast e-stop has its own sequence, under car id 255). A frame of the other direction
    is not counted in any car's stats, only in ``wrong_direction``.
    """

    def __init__(self, direction: Direction):
        if not isinstance(direction, Direction):
            raise ValueError(f"direction: expected a Direction, got {direction!r}")
        self.direction = direction
        self.wrong_direction = 0
        self._stats: dict[int, LinkStats] = {}

    def observe(self, frame: Frame) -> LinkStats | None:
        """Count ``frame`` under its car id; returns that car's stats (None: wrong direction)."""
        if frame.frame_type.direction is not self.direction:
            self.wrong_direction += 1
            return None
        stats = self._stats.setdefault(frame.car_id, LinkStats())
        stats.observe(frame)
        return stats

    def __getitem__(self, car_id: int) -> LinkStats:
        """The stats of ``car_id``; `KeyError` if it has not been heard."""
        return self._stats[car_id]

    def __contains__(self, car_id: object) -> bool:
        return car_id in self._stats

    def car_ids(self) -> tuple[int, ...]:
        """Car ids heard so far, ascending."""
        return tuple(sorted(self._stats))
