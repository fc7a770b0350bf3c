"""The hostile campaign's own checker (campaign/common.py): it recomputes,
from a run's time series and resolved configuration, what results.json
claims of a complete run. It broke silently once (per-rail strokes made it
fail to unpack, and it counted every such run as unverifiable), so here it
must pass a clean run and catch each kind of tampering."""

from __future__ import annotations

import importlib.util
import json
from pathlib import Path

import numpy as np
import pytest

from lindelta.cli import main

ROOT = Path(__file__).resolve().parents[1]
_spec = importlib.util.spec_from_file_location("campaign_common", ROOT / "campaign" / "common.py")
common = importlib.util.module_from_spec(_spec)
_spec.loader.exec_module(common)

# a printer-sized robot, vertical rails, gravity along -Z, one stroke per rail
CFG = '''[robot]
a = 0.12
c = 0.02
d = 0.03
L = 0.25
z_min = 0.25
z_max = 0.45
m_p = 0.1
m_s = 0.15
m_l = 0.02
gravity = [0.0, 0.0, -9.81]
q_min = [0.0, 0.01, 0.0]
q_max = [0.44, 0.43, 0.44]
[trajectory]
type = "hold"
point = [0.0, 0.0, 0.35]
[controller]
type = "ctc"
kp = 1500.0
kv = 200.0
force_limit = 40.0
[plant]
type = "{plant}"
[simulation]
duration = 0.2
start = [0.0, 0.0, 0.35]
'''


@pytest.fixture(scope="module", params=["rigid-rod", "mujoco"])
def run_dir(request, tmp_path_factory):
    d = tmp_path_factory.mktemp(request.param)
    cfg = d / "run.toml"
    cfg.write_text(CFG.format(plant=request.param))
    out = d / "out"
    assert main(["simulate", str(cfg), "--out", str(out)]) == 0
    return out


def _tampered(out: Path, tmp: Path, csv_edit=None, doc_edit=None) -> list:
    """The checker's violations for a copy of ``out`` with an edit."""
    import shutil

    new = tmp / "copy"
    shutil.copytree(out, new)
    doc = json.loads((new / "results.json").read_text())
    run = next(iter(doc["runs"].values()))
    if csv_edit is not None:
        path = new / run["timeseries"]
        lines = path.read_text().splitlines()
        body = [i for i, ln in enumerate(lines) if not ln.startswith("#")]
        header = lines[body[0]].split(",")
        k = body[len(body) // 2]                       # a sample in the middle
        vals = lines[k].split(",")
        for name, value in csv_edit.items():
            vals[header.index(name)] = repr(value)
        lines[k] = ",".join(vals)
        path.write_text("\n".join(lines) + "\n")
    if doc_edit is not None:
        doc_edit(run)
        (new / "results.json").write_text(json.dumps(doc))
    return common.verify_complete(new, json.loads((new / "results.json").read_text()))


def test_a_clean_run_checks_clean(run_dir):
    assert common.check_sim_dir(run_dir, 0) == []


def test_a_slider_beyond_its_own_rails_stop_is_caught(run_dir, tmp_path):
    # rail 2 stops at 0.43 m; 0.435 m is inside rails 1 and 3's strokes
    v = _tampered(run_dir, tmp_path, csv_edit={"q2_m": 0.435})
    assert any(x.startswith("slider above q_max") for x in v), v


def test_a_force_beyond_the_controllers_limit_is_caught(run_dir, tmp_path):
    v = _tampered(run_dir, tmp_path, csv_edit={"f3_n": 41.0})
    assert any(x.startswith("force beyond its limit") for x in v), v


def test_a_claimed_largest_force_that_is_not_the_applied_one_is_caught(run_dir, tmp_path):
    def lie(run):
        run["metrics"]["max_abs_force_n"] = run["metrics"]["max_abs_force_n"] * 0.5
    v = _tampered(run_dir, tmp_path, doc_edit=lie)
    assert any(x.startswith("max_abs_force_n") for x in v), v


def test_mujocos_per_rail_slider_range_is_read(run_dir, tmp_path):
    doc = json.loads((run_dir / "results.json").read_text())
    simd = next(iter(doc["runs"].values()))["simulation"]["plant"]
    if "slider_range_m" not in simd:
        assert doc["plant"] == "rigid-rod"
        return
    rng = np.asarray(simd["slider_range_m"], float)
    assert rng.shape == (3, 2)                         # one range per rail

    def narrow(run):                                   # rail 3's range ends below its carriage
        r = run["simulation"]["plant"]["slider_range_m"]
        r[2][1] = 0.05
    v = _tampered(run_dir, tmp_path, doc_edit=narrow)
    assert any(x.startswith("slider at MuJoCo's slider range") for x in v), v
