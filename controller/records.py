"""Per-tick records (frozen dataclasses) stored as numpy columns, in fixed memory if asked.

A 1 kHz loop that keeps every tick's record as a Python object grows by tens of MB a minute.
Here each field is a column, allocated (and written, so that the memory is resident from the
start) at the first record. With a `capacity`, a full store drops every other row and from
then on keeps every `stride`-th record (stride 1, 2, 4, ...): a run of any length keeps at most
`capacity` rows spread evenly over it, the start at full resolution until it fills. Without
one, it keeps every record, growing by doubling.
"""

from collections.abc import Mapping
from dataclasses import fields
from typing import Generic, TypeVar

import numpy as np

R = TypeVar("R")
FIRST_ROWS = 1024
"""Rows a store without a capacity starts with."""


class TickRecords(Generic[R]):
    def __init__(
        self,
        record_type: type[R],
        capacity: int | None = None,
        dtypes: Mapping[str, type] | None = None,
    ) -> None:
        """`dtypes`: per field, the column's dtype (default float64, bool for booleans)."""
        if capacity is not None and capacity < 2:
            raise ValueError(f"capacity {capacity}: at least 2 rows")
        self.names = [f.name for f in fields(record_type)]  # type: ignore[arg-type]
        self.capacity = capacity
        self._dtypes = dict(dtypes or {})
        self._columns: dict[str, np.ndarray] = {}
        self.rows = 0
        """Rows kept."""
        self.seen = 0
        """Records appended."""
        self.stride = 1
        """Records per kept row: the i-th record (from 0) is kept when i % stride == 0."""
        self.last: R | None = None
        """The latest record appended (kept or not)."""

    def _allocate(self, record: R, rows: int) -> None:
        for name in self.names:
            value = np.asarray(getattr(record, name))
            numeric = value.dtype.kind in "iuf"  # an int first value must not make it int
            dtype = self._dtypes.get(name, np.float64 if numeric else value.dtype)
            column = np.empty((rows, *value.shape), dtype=dtype)
            column.fill(0)  # resident now, not page by page during the run
            self._columns[name] = column

    def append(self, record: R) -> None:
        self.last = record
        index, self.seen = self.seen, self.seen + 1
        if index % self.stride:
            return
        if not self._columns:
            self._allocate(record, self.capacity or FIRST_ROWS)
        if self.rows == len(self._columns[self.names[0]]):
            self._make_room()
            if index % self.stride:
                return
        for name, column in self._columns.items():
            column[self.rows] = getattr(record, name)
        self.rows += 1

    def _make_room(self) -> None:
        if self.capacity is None:
            for name, column in self._columns.items():
                grown = np.empty((2 * len(column), *column.shape[1:]), dtype=column.dtype)
                grown[: self.rows] = column[: self.rows]
                self._columns[name] = grown
            return
        kept = (self.rows + 1) // 2
        for column in self._columns.values():
            column[:kept] = column[: self.rows : 2]
        self.rows = kept
        self.stride *= 2

    def __len__(self) -> int:
        return self.rows

    def columns(self) -> dict[str, np.ndarray]:
        """Each field's kept rows (copies), in order; empty (0,) arrays before any record."""
        if not self._columns:
            return {n: np.zeros(0, dtype=self._dtypes.get(n, np.float64)) for n in self.names}
        return {name: column[: self.rows].copy() for name, column in self._columns.items()}
