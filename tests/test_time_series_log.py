"""A component's CSV log keeps every row exactly once when a stop signal interrupts one of its
flushes (the handler raises StoppedError in the main thread, at the first point Python checks for
signals, e.g. right after a C call such as the file's write returns)."""

from __future__ import annotations

import pytest

from tools.run_folder import TimeSeriesLog, read_log
from tools.stack.component import StoppedError


class StopAfterWrite:
    """A file whose first write goes through and then raises the stop, as the signal handler
    would right after the write returns."""

    def __init__(self, file) -> None:
        self.file = file
        self.stopped = False

    def write(self, text: str) -> int:
        n = self.file.write(text)
        if not self.stopped:
            self.stopped = True
            raise StoppedError("SIGTERM")
        return n

    def __getattr__(self, name: str):
        return getattr(self.file, name)


class StopWhileFormatted:
    """A logged value whose first formatting raises the stop (the handler running inside the
    flush's formatting)."""

    def __init__(self, value: float) -> None:
        self.value = value
        self.stopped = False

    def __float__(self) -> float:
        if not self.stopped:
            self.stopped = True
            raise StoppedError("SIGTERM")
        return self.value


def test_a_stop_just_after_a_flush_writes_does_not_write_its_rows_twice(tmp_path):
    path = tmp_path / "plant.csv"
    with pytest.raises(StoppedError), TimeSeriesLog(path, ["t", "x"], flush_every=3) as log:
        log._file = StopAfterWrite(log._file)
        for k in range(5):
            log.write((0.02 * k, float(k)))  # the stop comes out of the flush of the third row
    assert read_log(path)["x"] == [0.0, 1.0, 2.0]


def test_a_stop_while_a_flush_formats_leaves_its_rows_for_the_close(tmp_path):
    path = tmp_path / "plant.csv"
    with pytest.raises(StoppedError), TimeSeriesLog(path, ["t", "x"], flush_every=3) as log:
        log.write((0.00, 0.0))
        log.write((0.02, StopWhileFormatted(1.0)))
        log.write((0.04, 2.0))
    assert read_log(path)["x"] == [0.0, 1.0, 2.0]
