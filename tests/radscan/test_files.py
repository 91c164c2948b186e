"""measurements.csv: exact text, and a resumed log keeps its rows up to the checkpoint."""

from __future__ import annotations

from pathlib import Path

import numpy as np
from hypothesis import given
from hypothesis import strategies as st

from radscan.files import HEADER, MeasurementLog, format_row, read_measurements

floats = st.floats(-1e3, 1e3, allow_nan=False)


@given(st.tuples(floats, floats, floats, floats, floats, floats, st.integers(0, 10**6)))
def test_a_row_reads_back_exactly(row: tuple) -> None:  # type: ignore[type-arg]
    text = format_row(row)
    assert [float(v) for v in text.split(",")[:6]] == [float(v) for v in row[:6]]
    assert int(text.split(",")[6]) == row[6]


def test_keep_drops_rows_after_the_checkpoint_and_a_torn_last_line(tmp_path: Path) -> None:
    path = tmp_path / "m.csv"
    log = MeasurementLog(path)
    rows = [(float(i), i + 1.0, 0.0, 0.0, 0.1, 0.0, i) for i in range(4)]
    for row in rows:
        log.append(row)
    log.close()
    with open(path, "a") as f:
        f.write("4.0,5.0,0.0")  # a kill in the middle of a line
    log = MeasurementLog(path, keep=10)
    assert log.rows == 4
    log.close()
    log = MeasurementLog(path, keep=2)
    log.append(rows[2])
    log.close()
    assert path.read_text() == HEADER + "".join(format_row(r) for r in rows[:3])
    np.testing.assert_array_equal(read_measurements(path)[:, 6], [0, 1, 2])
