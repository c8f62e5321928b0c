"""Long runs stay flat: a node's tick records and timings live in fixed memory. TickRecords
with a capacity keeps at most that many rows, spread evenly over any number of ticks, the
columns allocated once; the histogram's percentiles are within 0.1 % of the exact ones."""

from dataclasses import dataclass

import numpy as np
import pytest

from controller.records import TickRecords
from hil.histogram import Histogram


@dataclass(frozen=True)
class _Tick:
    time_s: float
    torque_nm: np.ndarray
    ok: bool


def _tick(i: int) -> _Tick:
    return _Tick(i * 1e-3, np.array([i, -i], dtype=np.float64), i % 2 == 0)


def test_a_bounded_store_keeps_capacity_rows_spread_evenly_in_fixed_memory() -> None:
    records = TickRecords(_Tick, capacity=1024)
    records.append(_tick(0))
    allocated = {name: (c.ctypes.data, c.nbytes) for name, c in records._columns.items()}
    for i in range(1, 600_000):  # ten minutes at 1 kHz
        records.append(_tick(i))
    assert records.seen == 600_000 and records.stride == 1024
    assert len(records) == 586  # ticks 0, 1024, 2048, ... below 600 000
    columns = records.columns()
    assert np.array_equal(columns["time_s"], np.arange(586) * 1024 * 1e-3)
    assert np.array_equal(columns["torque_nm"][:, 1], -np.arange(586) * 1024.0)
    assert columns["ok"].dtype == np.bool_ and columns["ok"].all()
    assert {n: (c.ctypes.data, c.nbytes) for n, c in records._columns.items()} == allocated
    assert records.last is not None and records.last.time_s == _tick(599_999).time_s


def test_an_unbounded_store_keeps_every_record() -> None:
    records = TickRecords(_Tick)
    for i in range(5000):
        records.append(_tick(i))
    assert len(records) == 5000 and records.stride == 1
    assert np.array_equal(records.columns()["time_s"], np.arange(5000) * 1e-3)


def test_an_empty_store_gives_empty_columns() -> None:
    assert all(c.size == 0 for c in TickRecords(_Tick).columns().values())


def test_an_int_first_value_does_not_make_a_float_column_int() -> None:
    records = TickRecords(_Tick)
    records.append(_Tick(0, np.zeros(2), True))  # time_s = 0 (an int)
    records.append(_Tick(0.5, np.zeros(2), True))
    assert records.columns()["time_s"].tolist() == [0.0, 0.5]


def test_histogram_percentiles_are_within_a_tenth_of_a_percent() -> None:
    values = np.random.default_rng(7).lognormal(np.log(2e-4), 0.6, 200_000)
    histogram = Histogram()
    histogram.extend(values)
    for q in (50, 90, 99, 99.9):
        assert histogram.percentile_s(q) == pytest.approx(np.percentile(values, q), rel=1e-3)
    assert histogram.max_s == values.max() and histogram.min_s == values.min()
    assert histogram.count == len(histogram) == values.size
    assert histogram.mean_s == pytest.approx(values.mean())


def test_histogram_memory_follows_the_range_not_the_count() -> None:
    histogram = Histogram()
    histogram.extend(np.full(100_000, 1e-3))
    one_value = len(histogram._counts)
    histogram.extend(np.random.default_rng(1).uniform(0.9e-3, 1.1e-3, 100_000))
    assert len(histogram._counts) <= one_value + 256  # one chunk more at most


def test_histogram_takes_zero_and_negative_values_in_its_lowest_bin() -> None:
    histogram = Histogram()
    histogram.extend([-2e-6, 0.0, 5e-4])
    assert histogram.min_s == -2e-6  # exact, though it shares the lowest bin (≤ 1 µs)
    assert histogram.percentile_s(50) <= 1.01e-6
    assert histogram.percentile_s(100) == 5e-4
