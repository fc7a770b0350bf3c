"""``examples/calibration_study.py`` runs (issue 18, item 16: it crashed with
ModuleNotFoundError: lindelta.calibration.model)."""

import os
import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]


def test_calibration_study_example_runs(tmp_path):
    env = dict(os.environ)
    env["PYTHONPATH"] = os.pathsep.join([str(ROOT / "src")] + (
        [env["PYTHONPATH"]] if env.get("PYTHONPATH") else []))
    proc = subprocess.run([sys.executable, str(ROOT / "examples" / "calibration_study.py"),
                           "--seeds", "1", "--out", str(tmp_path / "study")],
                          capture_output=True, text=True, env=env, timeout=300)
    assert proc.returncode == 0, proc.stderr
    table = (tmp_path / "study" / "calibration_study.md").read_text()
    rows = [line for line in table.splitlines() if line.startswith("| printer")
            or line.startswith("| paper")]
    assert len(rows) == 6
    assert "probe rank" in table and "Traceback" not in proc.stderr
