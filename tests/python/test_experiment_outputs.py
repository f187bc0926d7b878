"""`pendubot run`'s files as a user's script reads them: trace.csv and metrics.json."""

import csv
import json
import math
import struct

COLUMNS = [
    "t", "theta1", "theta2", "omega1", "omega2", "tau1",
    "flat_output", "flat_reference", "tracking_error", "disturbance_estimate", "applied",
]
METRIC_KEYS = {
    "max_abs_tracking_error", "max_abs_tracking_error_before_disturbance",
    "rms_tracking_error", "max_abs_torque", "theta1_range", "theta2_range",
    "steps", "wall_time_s",
}


def read_trace(path):
    with open(path, newline="") as f:
        reader = csv.reader(f)
        header = next(reader)
        rows = [[float(v) for v in row] for row in reader]
    return header, rows


def test_trace_columns_and_exact_floats(paper_run):
    out, _ = paper_run
    header, rows = read_trace(out / "trace.csv")
    assert header == COLUMNS
    assert len(rows) == 50_000
    assert all(len(r) == len(COLUMNS) for r in rows)
    assert all(math.isfinite(v) for r in rows for v in r)
    # t_k = k * 1 ms, computed exactly as the controller does.
    assert all(r[0] == k * 0.001 for k, r in enumerate(rows))
    # Every printed float reads back to the same bits as Python's shortest repr.
    with open(out / "trace.csv") as f:
        next(f)
        for line in list(f)[:2000]:
            for text in line.strip().split(","):
                value = float(text)
                assert struct.pack("<d", float(repr(value))) == struct.pack("<d", value)


def test_metrics_json_matches_stdout_and_the_trace(paper_run):
    out, printed = paper_run
    metrics = json.loads((out / "metrics.json").read_text())
    assert set(metrics) == METRIC_KEYS
    assert {k: v for k, v in metrics.items() if k != "wall_time_s"} == {
        k: v for k, v in printed.items() if k != "wall_time_s"
    }
    _, rows = read_trace(out / "trace.csv")
    e = [r[8] for r in rows]
    assert metrics["steps"] == len(rows)
    assert metrics["max_abs_tracking_error"] == max(abs(v) for v in e)
    assert metrics["max_abs_tracking_error_before_disturbance"] == max(
        abs(r[8]) for r in rows if r[0] < 22.0
    )
    assert math.isclose(metrics["rms_tracking_error"], math.sqrt(sum(v * v for v in e) / len(e)), rel_tol=1e-12)
    assert metrics["max_abs_torque"] == max(abs(r[5]) for r in rows)
    assert metrics["theta1_range"] == [min(r[1] for r in rows), max(r[1] for r in rows)]
    assert metrics["theta2_range"] == [min(r[2] for r in rows), max(r[2] for r in rows)]


def test_the_paper_experiment_is_stable(paper_run):
    _, m = paper_run
    assert m["max_abs_tracking_error_before_disturbance"] < 0.1
    assert -math.radians(60) < m["theta2_range"][0] and m["theta2_range"][1] < math.radians(60)
    assert m["steps"] == 50_000
