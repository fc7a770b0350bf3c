"""Run metrics against hand computations."""

import math

import numpy as np
import pytest

from lindelta.experiments.metrics import PAPER_TABLE3, ratios, run_metrics
from lindelta.simulation import SimResult


def _result(n=4, complete=True, message="", extra=None, summary=None):
    t = np.arange(n) * 1e-3
    z = np.zeros((n, 3))
    res = SimResult(t=t, q=z.copy(), qd=z.copy(), q_ref=z.copy(), qd_ref=z.copy(),
                    qdd_ref=z.copy(), p=z.copy(), p_ref=z.copy(), f=z.copy(),
                    extra=extra or {}, complete=complete, message=message,
                    meta={"plant_summary": summary or {}})
    return res


def test_rmse_and_maxima_by_hand():
    res = _result()
    # task errors p_ref - p: x = (3, -4, 0, 0) mm, y = (1, 1, 1, 1) mm, z = (0, 0, 0, 2) mm
    res.p_ref[:, 0] = [3e-3, -4e-3, 0, 0]
    res.p_ref[:, 1] = 0.5
    res.p[:, 1] = 0.5 - 1e-3
    res.p[:, 2] = [0.4, 0.4, 0.4, 0.4 - 2e-3]
    res.p_ref[:, 2] = 0.4
    # joint errors q_ref - q: (2, 2, 2, 2) mm on q1; (-6, 0, 0, 0) mm on q3
    res.q[:, 0] = -2e-3
    res.q_ref[0, 2] = -6e-3
    res.f[:] = [[1.0, -7.5, 0.0], [2.0, 3.0, 4.0], [0, 0, 0], [0, 0, 0]]
    m = run_metrics(res)
    # hand: sqrt((9 + 16) / 4) = 2.5 mm; 1 mm; sqrt(4 / 4) = 1 mm
    assert m["rmse_m"]["x"] == pytest.approx(2.5e-3, rel=1e-12)
    assert m["rmse_m"]["y"] == pytest.approx(1e-3, rel=1e-9)
    assert m["rmse_m"]["z"] == pytest.approx(1e-3, rel=1e-9)
    # q1: 2 mm everywhere; q2: 0; q3: sqrt(36 / 4) = 3 mm
    assert m["joint_rmse_m"] == pytest.approx([2e-3, 0.0, 3e-3], rel=1e-12, abs=1e-15)
    assert m["max_abs_error_m"] == pytest.approx(4e-3, rel=1e-12)
    assert m["max_abs_force_n"] == 7.5
    assert m["complete"] is True and m["message"] == ""
    assert m["n_samples"] == 4 and m["duration_s"] == pytest.approx(3e-3)


def test_rmse_matches_independent_loop_on_random_data():
    rng = np.random.default_rng(3)
    res = _result(n=257)
    res.p = rng.normal(size=(257, 3))
    res.p_ref = rng.normal(size=(257, 3))
    m = run_metrics(res)
    for k, ax in enumerate("xyz"):
        acc = 0.0
        for i in range(257):
            acc += (res.p_ref[i, k] - res.p[i, k]) ** 2
        assert m["rmse_m"][ax] == pytest.approx(math.sqrt(acc / 257), rel=1e-12)


def test_plant_diagnostics_from_extra_and_summary():
    extra = {"constraint_residual_m": np.array([1e-9, 3e-8, 2e-9, 0.0]),
             "platform_tilt_rad": np.array([0.0, -4e-6, 1e-6, 2e-6])}
    res = _result(extra=extra, summary={"max_constraint_residual_m": 5e-8, "note": "text",
                                        "n_steps": 40})
    m = run_metrics(res)
    # the plant's own run maximum (over physics sub-steps) is larger and wins
    assert m["max_constraint_residual_m"] == 5e-8
    assert m["max_platform_tilt_rad"] == 4e-6
    assert m["n_steps"] == 40 and isinstance(m["n_steps"], int)
    assert "note" not in m


def test_incomplete_run_is_marked_and_measured_on_what_exists():
    res = _result(complete=False, message="plant diverged at t = 0.002 s")
    res.p_ref[:, 0] = [1e-3, 1e-3, 1e-3, np.nan]
    m = run_metrics(res)
    assert m["complete"] is False and "diverged" in m["message"]
    assert m["rmse_m"]["x"] == pytest.approx(1e-3)


def test_paper_table3_agrees_with_the_documented_table():
    """PAPER_TABLE3 and the table of docs/conventions.md are two statements of the
    paper's Table III; they must agree (each number parsed from the Markdown)."""
    from pathlib import Path

    text = (Path(__file__).resolve().parents[1] / "docs" / "conventions.md").read_text()
    rows = {}
    for line in text.splitlines():
        cells = [c.strip() for c in line.strip().strip("|").split("|")]
        if len(cells) == 4 and cells[0] in ("PID", "CTC"):
            rows[cells[0].lower()] = dict(zip("xyz", (float(c) for c in cells[1:])))
    assert set(rows) == {"ctc", "pid"}
    for run in ("ctc", "pid"):
        assert PAPER_TABLE3[run]["rmse_m"] == rows[run]


def test_ratios_of_a_run_with_known_errors():
    """A run whose task error is a constant (ex, ey, ez) has RMSE |e| per axis;
    its ratios to the paper's Table III are those numbers over the paper's."""
    ours = {}
    for run, e in (("ctc", (1.2e-4, -3.4e-3, 0.0)), ("pid", (-2e-5, 1e-3, 4e-4))):
        res = _result(n=50)
        res.p_ref[:] = np.array([0.0, 0.0, 0.4]) + np.array(e)
        res.p[:] = [0.0, 0.0, 0.4]
        ours[run] = run_metrics(res)
    r = ratios(ours)
    assert r["ctc"]["x"] == pytest.approx(1.2e-4 / 6.0694e-05, rel=1e-12)
    assert r["ctc"]["y"] == pytest.approx(3.4e-3 / 0.0017, rel=1e-12)
    assert r["ctc"]["z"] == 0.0
    assert r["pid"]["x"] == pytest.approx(2e-5 / 4.3934e-05, rel=1e-12)
    assert r["pid"]["z"] == pytest.approx(4e-4 / 1.5499e-04, rel=1e-12)
    # a run that is missing is left out; one without samples gives NaN, not an error
    assert set(ratios({"ctc": ours["ctc"]})) == {"ctc"}
    empty = run_metrics(_result(n=0))
    assert all(math.isnan(v) for v in ratios({"pid": empty})["pid"].values())
