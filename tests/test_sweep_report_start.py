"""summary.md of a sweep says where its runs start and how far from their
reference (issue 18: every summary cited the paper's 25 mm start in Y,
whatever the sweep's start and trajectory)."""

from __future__ import annotations

from pathlib import Path

from lindelta.sweep import load_sweep, run_sweep
from lindelta.sweep.report import start_text

ROOT = Path(__file__).resolve().parents[1]

# a set point held from 10 mm off it (6 mm in X, 8 mm in Y), not the paper's start
HOLD = """
name = "hold-start"
[base.plant]
type = "rigid-rod"
[base.controller]
type = "ctc"
kp = 400.0
kv = 40.0
[base.trajectory]
type = "hold"
point = [0.0, 0.0, 0.4]
[base.simulation]
duration = 0.2
start = [0.006, 0.008, 0.4]
[sweep]
mode = "grid"
[sweep.grid]
"controller.kv" = [20.0, 40.0]
"""


def test_a_non_paper_sweep_states_its_own_start(tmp_path):
    cfg = tmp_path / "s.toml"
    cfg.write_text(HOLD)
    run_sweep(cfg, tmp_path / "out", workers=0, progress=False)
    md = (tmp_path / "out" / "summary.md").read_text()
    assert "the initial 25 mm error" not in md and "paper's" not in md, md
    assert ("the runs start at rest at (6, 8, 400) mm, 10 mm from the reference's start "
            "(0, 0, 400) mm (error in X, Y, Z: (-6, -8, 0) mm).") in md, md


def test_a_swept_start_or_reference_is_said_to_vary():
    text = HOLD.replace('"controller.kv" = [20.0, 40.0]',
                        '"trajectory.point" = [[0.0, 0.0, 0.4], [0.0, 0.01, 0.4]]')
    spec = _load(text)
    assert start_text(spec).endswith("for the base experiment; the swept `trajectory.point` "
                                      "changes it from run to run.")
    spec = _load(HOLD.replace("start = [0.006, 0.008, 0.4]", 'start = "reference"'))
    assert start_text(spec) == "the runs start on the reference, moving with it (no initial error)."


def test_the_paper_sweeps_still_say_25_mm_in_y():
    for name in ("sweep_gains.toml", "sweep_payload.toml"):   # m_load moves no start
        s = start_text(load_sweep(ROOT / "examples" / name))
        assert s.startswith("the runs start at rest at (0, 0, z_min) = (0, 0, 341.1) mm, 25 mm "
                            "from the reference's start (0, 25, 341.1) mm"), s
        assert s.endswith("(error in X, Y, Z: (0, 25, 0) mm)."), s


def _load(text, _n=[0]):
    import tempfile
    d = Path(tempfile.mkdtemp())
    p = d / "s.toml"
    p.write_text(text)
    return load_sweep(p)
