"""Hostile inputs to ``lindelta cycle`` (issue 18): refused in one line,
exit 2, before any work and before the output directory is claimed, with
the work they would ask for in the message."""

from __future__ import annotations

import time
from pathlib import Path

import pytest

from lindelta.cli import main

ROOT = Path(__file__).resolve().parents[1]
EXAMPLE = (ROOT / "examples" / "pick_and_place.toml").read_text()


def _cycle(tmp_path, capsys, old, new, before_work=True):
    assert old in EXAMPLE
    cfg = tmp_path / "c.toml"
    cfg.write_text(EXAMPLE.replace(old, new))
    out = tmp_path / "out"
    t0 = time.perf_counter()
    code = main(["cycle", str(cfg), "--out", str(out)])
    elapsed = time.perf_counter() - t0
    err = capsys.readouterr().err
    lines = [ln for ln in err.splitlines() if ln.strip()]
    assert code == 2 and len(lines) == 1 and lines[0].startswith("lindelta: error: "), err
    assert "Traceback" not in err
    if before_work:
        assert not out.exists(), "refused after claiming the output directory"
    return lines[0], elapsed


def test_a_huge_force_limit_is_refused(tmp_path, capsys):
    msg, dt = _cycle(tmp_path, capsys, "force_limit = 150.0", "force_limit = 1e308")
    assert "[actuators] force_limit: 1e+308 N is beyond 100000 N" in msg
    assert dt < 5.0


def test_a_tiny_speed_limit_is_refused_with_the_work_it_asks_for(tmp_path, capsys):
    """1e-9 m/s asked for 10.8 TiB; the message gives the duration and the
    samples before anything is timed."""
    msg, dt = _cycle(tmp_path, capsys, "speed_limit = 3.0", "speed_limit = 1e-9")
    assert "[actuators] speed_limit" in msg and "the cycle lasts at least" in msg
    assert "samples of its time series" in msg and "MiB" in msg and "up to 120 s" in msg
    assert dt < 10.0


def test_a_huge_dwell_is_refused(tmp_path, capsys):
    msg, _ = _cycle(tmp_path, capsys, "dwell = 0.05", "dwell = 1e308")
    assert "[cycle] dwell: 1e+308 s" in msg and "up to 120 s" in msg
    msg, _ = _cycle(tmp_path, capsys, "dwell = 0.05", "dwell = 61.0")
    assert "[cycle] dwell: 61 s" in msg and "2.44e+05 samples" in msg


def test_an_infeasible_payload_is_named(tmp_path, capsys):
    """The force limit holds the light payloads, not 5 kg: the message says which."""
    # 4 kg is held at 80 N (its gravity load about 60 N), 5 kg is not
    # (found by the timing itself, after the output directory is claimed)
    msg, _ = _cycle(tmp_path, capsys, "force_limit = 150.0", "force_limit = 40.0",
                    before_work=False)
    assert "payload 0 kg:" not in msg
    assert "payload " in msg and "no feasible timing" in msg, msg
