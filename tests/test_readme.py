"""The README's Python example runs as written, and its commands exist."""

import argparse
import re
from pathlib import Path

import numpy as np

from lindelta.cli import build_parser

README = (Path(__file__).resolve().parents[1] / "README.md").read_text()


def test_readme_python_example_runs(tmp_path):
    """Every Python block of the README, in order, in a fresh process (as a
    user runs it: ``import lindelta`` loads its subpackages on first use)."""
    import json
    import subprocess
    import sys

    blocks = re.findall(r"```python\n(.*?)```", README, flags=re.S)
    assert len(blocks) >= 2, "README has no Python example"
    first = "\n".join(ln for ln in blocks[0].splitlines() if "print(" not in ln)
    code = (first + "\nimport json, sys\nrmse = (((res.p_ref - res.p) ** 2).mean(axis=0) ** 0.5)"
            "\nprint('RESULT', json.dumps([rmse.tolist(), list(M.shape), list(G.shape)]))\n"
            + "\n".join(blocks[1:]) + "\nprint('FIGURES', json.dumps(sorted(figs)))\n")
    src = Path(__file__).resolve().parents[1] / "src"
    (tmp_path / "readme_example.py").write_text(code)    # a user's script (numba caches its law)
    r = subprocess.run([sys.executable, "readme_example.py"], cwd=tmp_path, capture_output=True,
                       text=True, timeout=900, env={**__import__("os").environ,
                                                    "PYTHONPATH": str(src)})
    assert r.returncode == 0, r.stderr[-3000:]
    line = next(ln for ln in r.stdout.splitlines() if ln.startswith("RESULT "))
    rmse, m_shape, g_shape = json.loads(line[len("RESULT "):])
    # the example is the paper's CTC run: its RMSE is the README table's CTC column
    np.testing.assert_allclose(rmse, [1.1941e-05, 2.0792e-03, 2.8836e-05], rtol=1e-3)
    assert m_shape == [3, 3] and g_shape == [3]
    figs = next(ln for ln in r.stdout.splitlines() if ln.startswith("FIGURES "))
    assert json.loads(figs[len("FIGURES "):]) == ["forces", "joint_errors", "task_errors",
                                                  "trajectory"]
    assert (tmp_path / "out" / "ctc" / "results.json").is_file()
    assert (tmp_path / "out" / "ctc" / "trajectory.png").is_file()


def test_readme_commands_are_real_subcommands():
    parser = build_parser()
    sub = next(a for a in parser._actions if isinstance(a, argparse._SubParsersAction))
    for cmd in re.findall(r"^    lindelta ([a-z-]+)", README, flags=re.M):
        assert cmd in sub.choices, cmd


def test_readme_walkthrough_numbers_are_what_the_commands_give(capsys, tmp_path):
    """The numbers the README's walkthrough quotes for its example files
    (the printer's workspace, its scaled cycle and motor verdict, the paper
    robot's cycle time) are what `workspace` and `cycle` print on this code,
    not numbers typed in: issue 18 moved the printer example to a real
    printer, and the old ones were stale."""
    import json
    import sys

    sys.path.insert(0, str(Path(__file__).resolve().parent))
    from cli_common import run

    ex = Path(__file__).resolve().parents[1] / "examples"
    text = " ".join(README.split())
    code, out, err = run(capsys, ["workspace", ex / "printer_delta.toml", "--out", tmp_path / "w"])
    assert code == 0, err
    ws = json.loads((tmp_path / "w" / "workspace.json").read_text())["workspace"]
    vol, r_mm, h_mm = re.search(r"For the printer: ([0-9.]+) L, a cylinder of radius ([0-9]+) mm "
                                r"over ([0-9]+) mm", text).groups()
    assert f"{ws['volume_m3'] * 1e3:.1f}" == vol
    assert f"{ws['cylinder']['radius_m'] * 1e3:.0f}" == r_mm
    assert f"{ws['cylinder']['height_m'] * 1e3:.0f}" == h_mm

    code, out, err = run(capsys, ["cycle", ex / "printer_delta.toml", "--out", tmp_path / "c"])
    assert code == 0, err
    scaled = re.search(r"scaled, ([0-9]+)/([0-9]+)/([0-9]+) mm\) cycle", text).groups()
    doc = json.loads((tmp_path / "c" / "cycle.json").read_text())
    g = next(r for r in doc["table"] if r["payload_kg"] == 0.2)["geometry"]
    got = (g["height_up_m"], g["span_m"], g["height_down_m"])
    assert [f"{v * 1e3:.0f}" for v in got] == list(scaled)
    torque = re.search(r"peak torque ([0-9.]+) of the rated curve", text).group(1)
    assert f"peak torque {torque} of the rated curve" in out + err

    code, out, err = run(capsys, ["cycle", ex / "pick_and_place.toml", "--out", tmp_path / "p"])
    assert code == 0, err
    t_s, picks = re.search(r"3 m/s: ([0-9.]+) s, ([0-9]+) picks per minute at 0.1 kg", text).groups()
    row = next(r for r in json.loads((tmp_path / "p" / "cycle.json").read_text())["table"]
               if r["payload_kg"] == 0.1)
    assert f"{row['cycle_time_s']:.3f}" == t_s and f"{row['picks_per_minute']:.0f}" == picks
