"""Every script in ``examples/`` runs, in a subprocess as a user runs it
(issue 18, item 16: ``calibration_study.py`` crashed with
ModuleNotFoundError: lindelta.calibration.model, and no test ran it).

A new script in ``examples/`` without an entry in ``SCRIPTS`` fails
``test_every_example_script_has_a_test``; the TOML examples are read by the
tests of the command each one is for.
"""

import json
import math
import os
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]

#: script -> the arguments of its test run (``{out}``: a fresh directory)
SCRIPTS = {
    "calibration_study.py": ["--seeds", "1", "--out", "{out}"],
    "identify_mujoco.py": ["{out}"],
}


def _run(script, tmp_path):
    out = tmp_path / "out"
    env = dict(os.environ)
    env["PYTHONPATH"] = os.pathsep.join([str(ROOT / "src")] + (
        [env["PYTHONPATH"]] if env.get("PYTHONPATH") else []))
    args = [a.replace("{out}", str(out)) for a in SCRIPTS[script]]
    proc = subprocess.run([sys.executable, str(ROOT / "examples" / script), *args],
                          capture_output=True, text=True, env=env, timeout=600, cwd=tmp_path)
    assert proc.returncode == 0, proc.stderr[-3000:]
    assert "Traceback" not in proc.stderr
    return out, proc


def test_every_example_script_has_a_test():
    assert sorted(p.name for p in (ROOT / "examples").glob("*.py")) == sorted(SCRIPTS)


def test_calibration_study_example_runs(tmp_path):
    out, _ = _run("calibration_study.py", tmp_path)
    table = (out / "calibration_study.md").read_text()
    rows = [line for line in table.splitlines() if line.startswith("| printer")
            or line.startswith("| paper")]
    assert len(rows) == 6
    assert "probe rank" in table


def test_identify_mujoco_example_runs_and_identifies(tmp_path):
    """The end-to-end identification example: its summary is complete, the
    exact model's masses land near the truth it printed, and CTC on the
    identified model tracks as well as on the true model."""
    out, proc = _run("identify_mujoco.py", tmp_path)
    doc = json.loads((out / "summary.json").read_text())
    params = {p["name"]: p for p in doc["parameters"]}
    assert {"m_P", "m_s", "m_l"} <= set(params)
    for p in params.values():   # 1 % force noise, 4 periods: within 2 % of the truth
        assert math.isclose(p["identified"], p["true"], rel_tol=0.02), p
    assert 0 < doc["holdout_rmse_away_from_reversals_relative"] < doc["holdout_rmse_relative"]
    rmse = doc["ctc_rmse_m"]
    assert math.isclose(rmse["reference: identified (exact)"], rmse["reference: true (exact)"],
                        rel_tol=0.01)
    assert rmse["reference: paper (w = 0.5, Table I)"] > 2 * rmse["reference: true (exact)"]
    assert (out / "identified_robot.toml").is_file()
    assert "CTC on the paper's helix" in proc.stdout
