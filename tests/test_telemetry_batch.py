"""An agent's telemetry batching (vehicle_agent/telemetry_batch.py): the first batch is shorter
by a share of the car's id, later ones are full, and one take splits at a message's most."""

from schemas.car import MAX_SAMPLES
from vehicle_agent.telemetry_batch import TelemetryBatch


def rows_until_due(batch: TelemetryBatch) -> int:
    for n in range(1, 10 * batch.batch):
        batch.add({"n": n})
        if batch.due():
            return n
    raise AssertionError("never due")


def test_the_first_batch_is_shorter_by_the_cars_share_and_later_ones_are_full():
    firsts = set()
    for car_id in range(1, 26):
        batch = TelemetryBatch(car_id, 25, gap_s=0.0)
        first = rows_until_due(batch)
        firsts.add(first)
        assert [len(m) for m in batch.take()] == [first]
        assert rows_until_due(batch) == 25
    assert firsts == set(range(1, 26))  # spread over every tick of a batch


def test_a_full_batch_waits_out_the_gap_until_half_a_message():
    batch = TelemetryBatch(car_id=4, batch=5, gap_s=3600.0)
    for _ in range(5):
        batch.add({})
    batch.take()  # just sent: the next waits the gap
    for n in range(1, MAX_SAMPLES // 2):
        batch.add({})
        assert not batch.due(), n
    batch.add({})
    assert batch.due()


def test_a_take_splits_the_rows_into_messages_of_at_most_max_samples():
    batch = TelemetryBatch(car_id=1, batch=5, gap_s=0.0)
    for n in range(2 * MAX_SAMPLES + 3):
        batch.add({"n": n})
    messages = batch.take()
    assert [len(m) for m in messages] == [MAX_SAMPLES, MAX_SAMPLES, 3]
    assert [row["n"] for m in messages for row in m] == list(range(2 * MAX_SAMPLES + 3))
    assert batch.rows == [] and batch.take() == []
