"""CSV tables, extrema.csv and summary.json: exact values, and what a killed run leaves."""

from __future__ import annotations

import json
import os
import subprocess
import sys
import textwrap
import time

import numpy as np
import pytest

from arlequin.analysis.extrema import Extremum
from arlequin.results.summary import TMP_PREFIX, to_jsonable, write_summary
from arlequin.results.tables import (
    EXTREMA_COLUMNS,
    CSVTable,
    read_numeric_table,
    read_table,
    write_extrema_csv,
)
from tests.children import kill, read_lines

posix_only = pytest.mark.skipif(os.name != "posix", reason="SIGKILL is POSIX")


def _read_lines(proc, n, timeout=30.0):
    return read_lines(proc, n, timeout)


_kill = kill


def test_floats_round_trip_bit_for_bit_through_append_and_append_block(tmp_path):
    rng = np.random.default_rng(7)
    special = np.array(
        [
            0.0,
            -0.0,
            1.0 / 3.0,
            5e-324,
            2.2250738585072014e-308,
            1.7976931348623157e308,
            -np.pi * 1e-17,
            np.inf,
            -np.inf,
            np.nan,
        ]
    )
    block = np.column_stack(
        [rng.standard_normal(200) * 10.0 ** rng.integers(-300, 300, 200), rng.uniform(-1, 1, 200)]
    )
    path = tmp_path / "t.csv"
    with CSVTable(path, ["a", "b"]) as tab:
        for x in special:
            tab.append([x, np.float64(x)])
        tab.append_block(block)
        assert tab.rows_written == special.size + 200
    header, data = read_numeric_table(path)
    assert header == ["a", "b"]
    expect = np.vstack([np.column_stack([special, special]), block])
    assert data.shape == expect.shape
    assert np.array_equal(
        data.view(np.int64)[~np.isnan(expect)], expect.view(np.int64)[~np.isnan(expect)]
    )
    assert np.array_equal(np.isnan(data), np.isnan(expect))


def test_rows_of_the_wrong_width_are_rejected(tmp_path):
    with CSVTable(tmp_path / "t.csv", ["time", "x"]) as tab:
        with pytest.raises(ValueError):
            tab.append([1.0])
        with pytest.raises(ValueError):
            tab.append_block(np.zeros((2, 3)))
        tab.append([1, 2.5])
    assert read_table(tmp_path / "t.csv") == (["time", "x"], [["1", "2.5"]])


def test_rows_are_handed_to_the_os_every_flush_rows_rows_and_on_flush(tmp_path):
    path = tmp_path / "t.csv"
    tab = CSVTable(path, ["i"], flush_rows=3, flush_seconds=1e9)
    for i in range(5):
        tab.append([i])
    assert read_table(path)[1] == [["0"], ["1"], ["2"]]  # 2 rows still buffered
    tab.flush()
    assert len(read_table(path)[1]) == 5
    tab.close()
    tab.close()  # idempotent


def test_comment_preamble_and_quoted_strings_read_back(tmp_path):
    path = tmp_path / "crater.csv"
    with CSVTable(
        path, ["name", "value"], preamble=["how: measured, on the face", "second"]
    ) as tab:
        tab.append(['a "b", c', 1.5])
    assert path.read_text().startswith("# how: measured, on the face\n# second\n")
    assert read_table(path) == (["name", "value"], [['a "b", c', "1.5"]])


def test_read_table_drops_a_torn_last_line(tmp_path):
    path = tmp_path / "t.csv"
    path.write_text("t,x\n0.0,1.0\n1.0,2.")
    assert read_table(path) == (["t", "x"], [["0.0", "1.0"]])


CSV_CHILD = textwrap.dedent("""
    import sys, time
    from arlequin.results.tables import CSVTable
    tab = CSVTable(sys.argv[1], ["i", "x"], flush_rows=10**9, flush_seconds=1e9)
    i = 0
    while True:
        tab.append([i, i / 7.0])
        i += 1
        if i % 5 == 0:
            tab.flush()
            print(i, flush=True)
            time.sleep(0.01)
""")


@posix_only
def test_sigkill_keeps_every_row_flushed_before_the_kill(tmp_path):
    path = tmp_path / "probes.csv"
    proc = subprocess.Popen(
        [sys.executable, "-c", CSV_CHILD, str(path)],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
    )
    reported = _read_lines(proc, 6)
    reported += _kill(proc)
    flushed = int(reported[-1])
    header, data = read_numeric_table(path)
    assert header == ["i", "x"]
    assert data.shape[0] >= flushed >= 30
    i = np.arange(data.shape[0], dtype=np.float64)
    assert np.array_equal(data[:, 0], i)
    assert np.array_equal(data[:, 1], i / 7.0)


def test_extrema_csv_has_the_contract_columns_and_exact_values(tmp_path):
    path = tmp_path / "extrema.csv"
    rows = {
        "centre": [
            Extremum(1, "max", 9.97e-06, 1.0000000000000002),
            Extremum(2, "min", 2.0e-05 / 3.0, -0.1),
        ],
        "rear, face": [Extremum(1, "min", 1e-6, -3.0)],
    }
    write_extrema_csv(path, rows)
    header, body = read_table(path)
    assert tuple(header) == EXTREMA_COLUMNS == ("probe", "n", "kind", "time", "value")
    assert body[0] == ["centre", "1", "max", repr(9.97e-06), repr(1.0000000000000002)]
    assert float(body[1][3]) == 2.0e-05 / 3.0
    assert body[2][0] == "rear, face"
    mixed = [
        ("p", 1, "max", 0.5, 2.0),
        ("p", Extremum(2, "min", 1.0, -2.0)),
        {"probe": "q", "n": 1, "kind": "min", "time": 0.25, "value": -1.5},
    ]
    write_extrema_csv(path, mixed)
    assert read_table(path)[1] == [
        ["p", "1", "max", "0.5", "2.0"],
        ["p", "2", "min", "1.0", "-2.0"],
        ["q", "1", "min", "0.25", "-1.5"],
    ]
    write_extrema_csv(path, [])
    assert read_table(path) == (list(EXTREMA_COLUMNS), [])
    with pytest.raises(ValueError):
        write_extrema_csv(path, [("p", 1, "peak", 0.5, 2.0)])


# -- summary.json ------------------------------------------------------------------------------


def test_summary_converts_numpy_values_to_plain_json(tmp_path):
    path = tmp_path / "summary.json"
    data = {
        "dt": np.float64(1.25e-9),
        "steps": np.int64(400),
        "sizes": np.array([3, 4], np.int32),
        "finished": np.bool_(False),
        "phases": {"fe": np.float32(0.5)},
        "bad": np.nan,
        "path": tmp_path,
        "pair": (1, 2.0),
    }
    write_summary(path, data)
    back = json.loads(path.read_text())
    assert back == {
        "dt": 1.25e-9,
        "steps": 400,
        "sizes": [3, 4],
        "finished": False,
        "phases": {"fe": 0.5},
        "bad": None,
        "path": str(tmp_path),
        "pair": [1, 2.0],
    }
    assert to_jsonable(np.array(2.5)) == 2.5


def test_a_failed_summary_write_leaves_the_previous_file_and_no_temporary(tmp_path):
    path = tmp_path / "summary.json"
    write_summary(path, {"finished": False})
    with pytest.raises(TypeError):
        write_summary(path, {"finished": True, "oops": object()})
    assert json.loads(path.read_text()) == {"finished": False}
    assert [p.name for p in tmp_path.iterdir()] == ["summary.json"]


SUMMARY_CHILD = textwrap.dedent("""
    import sys
    from arlequin.results.summary import write_summary
    big = ["x" * 1000] * 3000  # ~3 MB: each rewrite takes a while, a kill lands inside often
    i = 0
    while True:
        write_summary(sys.argv[1], {"i": i, "finished": False, "pad": big}, fsync=False)
        print(i, flush=True)
        i += 1
""")


@posix_only
def test_summary_rewrite_is_atomic_under_sigkill(tmp_path):
    # Kill the rewriting loop at three moments: the file always parses, with a complete version.
    path = tmp_path / "summary.json"
    rng = np.random.default_rng(3)
    for _ in range(3):
        proc = subprocess.Popen(
            [sys.executable, "-c", SUMMARY_CHILD, str(path)],
            stdout=subprocess.PIPE,
            stderr=subprocess.PIPE,
            text=True,
        )
        reported = _read_lines(proc, 1)
        time.sleep(rng.uniform(0.0, 0.05))
        reported += _kill(proc)
        back = json.loads(path.read_text())
        assert back["i"] >= int(reported[-1])
        assert len(back["pad"]) == 3000
        for p in tmp_path.iterdir():  # a killed rewrite may leave its temporary, never a torn file
            assert p.name == "summary.json" or p.name.startswith(TMP_PREFIX)
