"""The command line: bad input gives one line on stderr and exit status 2,
never a traceback; results are never lost and user files never deleted."""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import pytest

from lindelta import __version__

ROOT = Path(__file__).resolve().parents[1]
EXAMPLES = ROOT / "examples"
FAST = ["--set", "plant.type=rigid-rod", "--set", "simulation.duration=0.2"]

from conftest import MINIMAL_EXPERIMENT as BASE  # noqa: E402


from cli_common import run  # noqa: E402


def assert_one_line_error(code, err, *words):
    assert code == 2, err
    assert "Traceback" not in err
    lines = err.strip().splitlines()
    assert len(lines) == 1, err
    assert lines[0].startswith("lindelta: error: "), err
    for w in words:
        assert w in lines[0], f"{w!r} not in {lines[0]!r}"


# --------------------------------------------------------------------------- #
BAD_CONFIGS = {
    "unknown key": (BASE + "\n[robot]\nm_lod = 1\n", ["[robot] m_lod", "m_load"]),
    "wrong type": (BASE.replace("duration = 0.2", "duration = 'x'"), ["[simulation] duration"]),
    "missing required": (BASE.replace("kv = 200.0\n", ""), ["[controller] kv", "missing"]),
    "NaN": (BASE.replace("kp = 1500.0", "kp = nan"), ["[controller] kp", "finite"]),
    "infinite": (BASE + "\n[robot]\nm_p = inf\n", ["[robot] m_p", "finite"]),
    "not TOML": ("[controller\n", ["not a valid TOML file", "line 1"]),
    "robot cannot be built": (BASE + "\n[robot]\nL = 0.1\n", ["[robot] L", "too short"]),
    "coinciding towers": (BASE + "\n[robot]\ntower_angles_deg = [0, 0.5, 120]\n",
                          ["[robot] tower_angles_deg", "coincide"]),
    "w outside [0, 1]": (BASE.replace("kv = 200.0", "kv = 200.0\nw = 2"), ["[controller] w"]),
    "gain not positive definite": (BASE.replace("kp = 1500.0", "kp = -1"),
                                   ["[controller] kp", "positive definite"]),
    "control rate not divided": (BASE.replace("duration = 0.2", "duration = 0.2\n"
                                              "control_rate = 700"),
                                 ["[simulation] control_rate"]),
    "non-positive duration": (BASE.replace("duration = 0.2", "duration = 0"),
                              ["[simulation] duration", "> 0"]),
    "trajectory leaves the workspace": (BASE + "\n[trajectory]\nz0 = 0.2\n",
                                        ["[trajectory]", "t = 0 s", "z limits"]),
}


@pytest.mark.parametrize("case", sorted(BAD_CONFIGS))
def test_simulate_bad_config(tmp_path, capsys, case):
    text, words = BAD_CONFIGS[case]
    cfg = tmp_path / "bad.toml"
    cfg.write_text(text)
    out = tmp_path / "out"
    code, _, err = run(capsys, ["simulate", str(cfg), "--out", str(out)])
    assert_one_line_error(code, err, str(cfg), *words)
    assert not out.exists()  # bad input writes nothing


def test_simulate_missing_file(tmp_path, capsys):
    code, _, err = run(capsys, ["simulate", str(tmp_path / "nope.toml"), "--out",
                                str(tmp_path / "o")])
    assert_one_line_error(code, err, "nope.toml", "does not exist")


def test_simulate_bad_override(tmp_path, capsys):
    code, _, err = run(capsys, ["simulate", str(EXAMPLES / "paper_ctc.toml"), "--out",
                                str(tmp_path / "o"), "--set", "controller.kvv=3"])
    assert_one_line_error(code, err, "[controller] kvv", "did you mean 'kv'")
    code, _, err = run(capsys, ["simulate", str(EXAMPLES / "paper_ctc.toml"), "--out",
                                str(tmp_path / "o"), "--set", "controller.kv"])
    assert_one_line_error(code, err, "KEY=VALUE")


def test_simulate_writes_results(tmp_path, capsys):
    out = tmp_path / "run"
    code, stdout, err = run(capsys, ["simulate", str(EXAMPLES / "paper_ctc.toml"),
                                     "--out", str(out), *FAST])
    assert code == 0, err
    assert "RMSE" in stdout
    doc = json.loads((out / "results.json").read_text())
    assert doc["complete"] is True and doc["plant"] == "rigid-rod"
    assert doc["lindelta_version"] == __version__
    assert doc["format_version"] == 2 and doc["kind"] == "simulate"
    assert list(doc["runs"]) == ["ctc"]
    entry = doc["runs"]["ctc"]
    assert entry["config"]["simulation"]["duration"] == 0.2
    assert entry["config"]["controller"]["kp"] == 1500.0
    assert entry["seeds"] == {"sensor": 0} and entry["timeseries"] == "timeseries.csv"
    assert doc["provenance"]["numpy"]
    rmse = entry["metrics"]["rmse_m"]
    assert set(rmse) == {"x", "y", "z"} and 0 < rmse["y"] < 0.025
    lines = (out / "timeseries.csv").read_text().splitlines()
    rows = [ln for ln in lines if not ln.startswith("#")]
    assert rows[0].startswith("t_s,") and len(rows) == 1 + 201
    assert not (out / "RUNNING").exists()


def test_output_dir_with_results_is_refused_and_user_files_kept(tmp_path, capsys):
    out = tmp_path / "run"
    args = ["simulate", str(EXAMPLES / "paper_pid.toml"), "--out", str(out), *FAST]
    assert run(capsys, args)[0] == 0
    mine = out / "notes.txt"
    mine.write_text("my notes")
    before = (out / "results.json").read_bytes()
    code, _, err = run(capsys, args)
    assert_one_line_error(code, err, "already holds lindelta results", "--force")
    assert (out / "results.json").read_bytes() == before
    code, _, err = run(capsys, args + ["--force"])
    assert code == 0, err
    assert mine.read_text() == "my notes"
    assert json.loads((out / "results.json").read_text())["complete"] is True


def test_non_empty_dir_of_user_files(tmp_path, capsys):
    out = tmp_path / "mine"
    out.mkdir()
    (out / "thesis.tex").write_text("do not delete")
    args = ["simulate", str(EXAMPLES / "paper_ctc.toml"), "--out", str(out), *FAST]
    code, _, err = run(capsys, args)
    assert_one_line_error(code, err, "not empty", "--force")
    assert sorted(p.name for p in out.iterdir()) == ["thesis.tex"]
    assert run(capsys, args + ["--force"])[0] == 0
    assert (out / "thesis.tex").read_text() == "do not delete"


def test_unwritable_output_dir(tmp_path, capsys):
    locked = tmp_path / "locked"
    locked.mkdir()
    locked.chmod(0o500)
    try:
        if os.access(locked, os.W_OK):
            pytest.skip("running as a user (root) for whom chmod does not remove write access")
        for target in (locked, locked / "sub"):
            code, _, err = run(capsys, ["simulate", str(EXAMPLES / "paper_ctc.toml"),
                                        "--out", str(target), *FAST])
            assert_one_line_error(code, err, str(locked))
    finally:
        locked.chmod(0o700)


def test_output_dir_that_cannot_be_created(tmp_path, capsys):
    """Also as root: /proc refuses new directories to everyone."""
    target = Path("/proc/lindelta-test-output")
    if not Path("/proc").is_dir() or os.access("/proc", os.W_OK) and target.exists():
        pytest.skip("no /proc on this system")
    code, _, err = run(capsys, ["simulate", str(EXAMPLES / "paper_ctc.toml"), "--out",
                                str(target), *FAST])
    assert_one_line_error(code, err, "cannot create output directory", str(target))


def test_output_path_is_a_file(tmp_path, capsys):
    f = tmp_path / "file"
    f.write_text("x")
    code, _, err = run(capsys, ["simulate", str(EXAMPLES / "paper_ctc.toml"), "--out",
                                str(f), *FAST])
    assert_one_line_error(code, err, "not a directory")
    assert f.read_text() == "x"


def test_failed_run_keeps_partial_results(tmp_path, capsys):
    """A PID with almost no gain lets the robot fall under gravity: the plant
    leaves the workspace, the run stops, and what was simulated is saved."""
    out = tmp_path / "fall"
    code, _, err = run(capsys, ["simulate", str(EXAMPLES / "paper_pid.toml"), "--out", str(out),
                                "--set", "plant.type=rigid-rod", "--set", "controller.kp=1e-3",
                                "--set", "controller.ki=0", "--set", "controller.kd=0",
                                "--set", "simulation.duration=1"])
    assert code == 1
    assert "Traceback" not in err and len(err.strip().splitlines()) == 1
    assert "tracking error" in err and "at t = " in err and "incomplete" in err
    doc = json.loads((out / "results.json").read_text())
    assert doc["complete"] is False and "tracking error" in doc["message"]
    rows = [ln for ln in (out / "timeseries.csv").read_text().splitlines()
            if not ln.startswith("#")]
    assert 2 < len(rows) - 1 < 1001  # some samples, fewer than a full run


def test_keyboard_interrupt(tmp_path, capsys, monkeypatch):
    import lindelta.config

    def interrupted(*a, **k):
        raise KeyboardInterrupt

    monkeypatch.setattr(lindelta.config, "run_experiment", interrupted)
    code, _, err = run(capsys, ["simulate", str(EXAMPLES / "paper_ctc.toml"), "--out",
                                str(tmp_path / "o"), *FAST])
    assert code == 130 and "interrupted" in err and "Traceback" not in err


# --------------------------------------------------------------------------- #
def test_usage_errors_exit_2(capsys):
    for argv in ([], ["frobnicate"], ["simulate"], ["simulate", "x.toml"],
                 ["reproduce", "--out", "d", "--plant", "simscape"],
                 ["animate", "d", "--out", "a.gif", "--fps", "0"]):
        code, _, err = run(capsys, argv)
        assert code == 2, argv
        assert "Traceback" not in err and "usage:" in err


def test_version(capsys):
    code, out, _ = run(capsys, ["--version"])
    assert code == 0 and out.strip() == f"lindelta {__version__}"


def test_export_mjcf_refuses_to_overwrite(tmp_path, capsys):
    pytest.importorskip("mujoco")
    target = tmp_path / "robot.xml"
    target.write_text("mine")
    code, _, err = run(capsys, ["export-mjcf", "--out", str(target)])
    assert_one_line_error(code, err, "already exists", "--force")
    assert target.read_text() == "mine"
    code, _, err = run(capsys, ["export-mjcf", "--out", str(tmp_path / "no" / "robot.xml")])
    assert_one_line_error(code, err, "does not exist")
    bad = tmp_path / "bad.toml"
    bad.write_text(BASE + "\n[robot]\nm_s = -1\n")
    code, _, err = run(capsys, ["export-mjcf", "--out", str(tmp_path / "r.xml"),
                                "--config", str(bad)])
    assert_one_line_error(code, err, "[robot] m_s")


def test_export_mjcf_writes_a_loadable_model(tmp_path, capsys):
    mujoco = pytest.importorskip("mujoco")
    pytest.importorskip("lindelta.plants.mujoco")
    target = tmp_path / "robot.xml"
    # --force replaces a model lindelta exported (a file of the user's is
    # refused: test_force_replaces_only_lindelta_outputs)
    assert run(capsys, ["export-mjcf", "--out", str(target)])[0] == 0
    code, _, err = run(capsys, ["export-mjcf", "--out", str(target), "--force",
                                "--config", str(EXAMPLES / "payload_unknown.toml")])
    assert code == 0, err
    model = mujoco.MjModel.from_xml_path(str(target))
    assert model.nu == 3


@pytest.mark.parametrize("cmd", [["animate", "{d}", "--out", "{t}/a.gif"], ["view", "{d}"],
                                 ["plot", "{d}"]])
def test_result_dir_commands_need_a_result_dir(tmp_path, capsys, cmd):
    missing = tmp_path / "missing"
    argv = [a.format(d=missing, t=tmp_path) for a in cmd]
    code, _, err = run(capsys, argv)
    assert_one_line_error(code, err, "does not exist")
    empty = tmp_path / "empty"
    empty.mkdir()
    argv = [a.format(d=empty, t=tmp_path) for a in cmd]
    code, _, err = run(capsys, argv)
    assert_one_line_error(code, err, "no results.json")
    (empty / "tune.json").write_text("{}")   # another command's output: said so
    code, _, err = run(capsys, argv)
    assert_one_line_error(code, err, "the output of 'lindelta tune' (tune.json)")


def test_sweep_bad_input(tmp_path, capsys):
    code, _, err = run(capsys, ["sweep", str(tmp_path / "nope.toml"), "--out",
                                str(tmp_path / "o")])
    assert code == 2 and "Traceback" not in err
    assert err.startswith("lindelta: error: ") and len(err.strip().splitlines()) == 1
    assert "not available" in err or "nope.toml" in err


def test_console_script_and_module_in_a_subprocess(tmp_path):
    """The real entry points: no traceback, status 2, one line."""
    cfg = tmp_path / "bad.toml"
    cfg.write_text(BASE + "\n[controller.model_robot]\nm_load = nan\n")
    for exe in ([sys.executable, "-m", "lindelta"],
                [str(Path(sys.executable).with_name("lindelta"))]):
        if not Path(exe[0]).exists():
            continue
        proc = subprocess.run(exe + ["simulate", str(cfg), "--out", str(tmp_path / "o")],
                              capture_output=True, text=True, timeout=120)
        assert proc.returncode == 2, proc.stderr
        assert "Traceback" not in proc.stderr
        assert proc.stderr.strip().splitlines() == [proc.stderr.strip()]
        assert "[controller.model_robot] m_load" in proc.stderr and str(cfg) in proc.stderr


def test_export_mjcf_takes_a_robot_only_config(tmp_path, capsys):
    mujoco = pytest.importorskip("mujoco")
    pytest.importorskip("lindelta.plants.mujoco")
    robot_only = tmp_path / "robot_only.toml"
    robot_only.write_text("[robot]\nL = 0.4\nm_p = 0.3\n")
    code, _, err = run(capsys, ["export-mjcf", "--out", str(tmp_path / "r.xml"),
                                "--config", str(robot_only)])
    assert code == 0, err
    paper = tmp_path / "paper.xml"
    assert run(capsys, ["export-mjcf", "--out", str(paper)])[0] == 0
    m_new = mujoco.MjModel.from_xml_path(str(tmp_path / "r.xml"))
    m_paper = mujoco.MjModel.from_xml_path(str(paper))
    assert m_new.nu == 3
    # the file's robot, not Table I: the heavier platform makes the model heavier
    assert sum(m_new.body_mass) - sum(m_paper.body_mass) == pytest.approx(0.3 - 0.18, abs=1e-9)
    bad = tmp_path / "bad_robot.toml"
    bad.write_text("[robot]\nz_max = 0.2\n")
    code, _, err = run(capsys, ["export-mjcf", "--out", str(tmp_path / "b.xml"),
                                "--config", str(bad)])
    assert_one_line_error(code, err, "bad_robot.toml", "[robot] z_min, z_max")
    assert not (tmp_path / "b.xml").exists()


@pytest.mark.parametrize("name", ["a.txt", "a", "a.gif.png", "a.png"])
def test_animate_refuses_an_output_that_is_not_a_gif(tmp_path, capsys, name):
    rd = tmp_path / "results"
    rd.mkdir()
    (rd / "results.json").write_text("{}")
    target = tmp_path / name
    code, _, err = run(capsys, ["animate", str(rd), "--out", str(target)])
    assert_one_line_error(code, err, ".gif", name)
    assert not target.exists()
    # the check comes first: it is reported even without a result directory
    code, _, err = run(capsys, ["animate", str(tmp_path / "missing"), "--out", str(target)])
    assert_one_line_error(code, err, ".gif")


# --------------------------------------------------------------------------- #
# user files are never replaced, with --force neither
def test_simulate_claims_its_outputs_before_the_simulation(tmp_path, capsys, monkeypatch):
    """A results.json or timeseries.csv of the user's in --out is refused
    before the simulation runs (not after it, losing the run)."""
    import lindelta.config

    ran = []
    real = lindelta.config.run_experiment
    monkeypatch.setattr(lindelta.config, "run_experiment",
                        lambda exp: ran.append(exp) or real(exp))
    for name in ("results.json", "timeseries.csv"):
        out = tmp_path / name.replace(".", "_")
        out.mkdir()
        (out / name).write_text("the user's own file")
        args = ["simulate", str(EXAMPLES / "paper_ctc.toml"), "--out", str(out), *FAST,
                "--force"]
        code, _, err = run(capsys, args)
        assert_one_line_error(code, err, "refusing to overwrite", name, "did not write")
        assert ran == [], "the simulation ran before the refusal"
        assert (out / name).read_text() == "the user's own file"
        assert not (out / "RUNNING").exists()
        other = "timeseries.csv" if name == "results.json" else "results.json"
        assert not (out / other).exists()
    # and with the names free, the same command runs (once) and writes both
    out = tmp_path / "free"
    code, _, err = run(capsys, ["simulate", str(EXAMPLES / "paper_ctc.toml"), "--out",
                                str(out), *FAST])
    assert code == 0, err
    assert len(ran) == 1 and (out / "results.json").is_file()
    assert (out / "timeseries.csv").is_file()


def _gif_bytes() -> bytes:
    import io as _io

    from PIL import Image

    buf = _io.BytesIO()
    Image.new("P", (4, 4)).save(buf, format="GIF")
    return buf.getvalue()


def test_export_mjcf_force_replaces_only_a_model_lindelta_exported(tmp_path, capsys):
    mujoco = pytest.importorskip("mujoco")
    pytest.importorskip("lindelta.plants.mujoco")
    hand_written = '<mujoco model="mine">\n  <worldbody/>\n</mujoco>\n'
    for text in ("old", hand_written, "", "<!-- generated by lindelta -->\n<notmujoco/>"):
        target = tmp_path / "mine.xml"
        target.write_text(text)
        code, _, err = run(capsys, ["export-mjcf", "--out", str(target), "--force"])
        assert_one_line_error(code, err, "refusing to overwrite", str(target), "--force",
                              "not an MJCF model written by 'lindelta export-mjcf'")
        assert target.read_text() == text
    # a directory, a symbolic link: refused too
    (tmp_path / "d.xml").mkdir()
    code, _, err = run(capsys, ["export-mjcf", "--out", str(tmp_path / "d.xml"), "--force"])
    assert_one_line_error(code, err, "is a directory")
    ours = tmp_path / "ours.xml"
    assert run(capsys, ["export-mjcf", "--out", str(ours)])[0] == 0
    link = tmp_path / "link.xml"
    link.symlink_to(ours)
    code, _, err = run(capsys, ["export-mjcf", "--out", str(link), "--force"])
    assert_one_line_error(code, err, "symbolic link")
    assert link.is_symlink()
    # lindelta's own export is replaced, with --force only
    code, _, err = run(capsys, ["export-mjcf", "--out", str(ours)])
    assert_one_line_error(code, err, "already exists", "--force")
    robot_only = tmp_path / "r.toml"
    robot_only.write_text("[robot]\nm_p = 0.3\n")
    before = ours.read_text()
    code, _, err = run(capsys, ["export-mjcf", "--out", str(ours), "--force", "--config",
                                str(robot_only)])
    assert code == 0, err
    assert ours.read_text() != before
    assert mujoco.MjModel.from_xml_path(str(ours)).nu == 3
    # with an XML declaration before it, an export is still recognised
    ours.write_text('<?xml version="1.0"?>\n' + before)
    assert run(capsys, ["export-mjcf", "--out", str(ours), "--force"])[0] == 0
    assert ours.read_text() == before


def test_animate_force_replaces_only_a_gif_lindelta_wrote(tmp_path, capsys, monkeypatch):
    import importlib

    anim = importlib.import_module("lindelta.viz.animate")  # the module, not the function

    rd = tmp_path / "results"
    code, _, err = run(capsys, ["simulate", str(EXAMPLES / "paper_ctc.toml"), "--out",
                                str(rd), *FAST])
    assert code == 0, err
    calls = []
    real = anim.animate
    monkeypatch.setattr(anim, "animate", lambda *a, **k: calls.append(a) or real(*a, **k))
    png = b"\x89PNG\r\n\x1a\n" + bytes(32)
    # a user's file, even a GIF of their own, is never replaced
    for content in (b"my notes", png, b"GIF", b"", _gif_bytes()):
        target = tmp_path / "a.gif"
        target.write_bytes(content)
        code, _, err = run(capsys, ["animate", str(rd), "--out", str(target), "--force"])
        assert_one_line_error(code, err, "refusing to overwrite", str(target),
                              "not a GIF written by 'lindelta animate'")
        assert target.read_bytes() == content and calls == []
    # a GIF lindelta wrote is replaced with --force (and only with it)
    target.unlink()
    assert run(capsys, ["animate", str(rd), "--out", str(target), "--fps", "5"])[0] == 0
    calls.clear()
    code, _, err = run(capsys, ["animate", str(rd), "--out", str(target)])
    assert_one_line_error(code, err, "already exists", "--force")
    code, _, err = run(capsys, ["animate", str(rd), "--out", str(target), "--force",
                                "--fps", "10"])
    assert code == 0, err
    assert len(calls) == 1
    from PIL import Image

    with Image.open(target) as im:
        assert im.format == "GIF" and im.n_frames == 3  # floor(0.2 s * 10) + 1
    # and lindelta's own GIF is replaced again
    assert run(capsys, ["animate", str(rd), "--out", str(target), "--force",
                        "--fps", "5"])[0] == 0
    with Image.open(target) as im:
        assert im.n_frames == 2


def test_a_sweep_of_2_to_the_64_runs_is_refused_at_once(tmp_path, capsys):
    """Four axes of 65536 values: once '0 runs ... complete' with exit 0."""
    sweep = tmp_path / "big.toml"
    sweep.write_text("base = 'base.toml'\n[sweep]\nmode = 'grid'\n[sweep.grid]\n" + "".join(
        f'"{k}" = {{low = 1.0, high = 2.0, num = 65536}}\n'
        for k in ("controller.kp", "controller.kv", "robot.m_load", "robot.m_p")))
    (tmp_path / "base.toml").write_text(BASE)
    out = tmp_path / "o"
    code, stdout, err = run(capsys, ["sweep", str(sweep), "--out", str(out)])
    assert_one_line_error(code, err, str(sweep), "[sweep.grid]", "more than the limit")
    assert stdout == "" and not out.exists()
