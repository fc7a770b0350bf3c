"""`lindelta view` in MuJoCo's interactive viewer, on a virtual display.

Runs where Xvfb is installed (`.ci/run` installs it when it can); skipped
elsewhere. The viewer is driven for real (GLFW window, software OpenGL); a
wrapper closes it after a number of frames so the test ends on its own.
"""

import os
import shutil
import subprocess
import sys
import time
from pathlib import Path

import pytest

pytestmark = pytest.mark.skipif(shutil.which("Xvfb") is None,
                                reason="Xvfb is not installed (no virtual display)")

DRIVER = r"""
import sys, time
import mujoco.viewer as mv
from lindelta.cli import main

frames = {"n": 0}
orig = mv.launch_passive

def launch(m, d, **kw):
    h = orig(m, d, **kw)
    sync = h.sync
    def counted(*a, **k):
        frames["n"] += 1
        if frames["n"] == 200:
            h.close()
        return sync(*a, **k)
    h.sync = counted
    return h

mv.launch_passive = launch
import lindelta.viz.viewer as pm
real_view = pm.view

def view(d):
    real_view(d, speed=50.0)
    print("FRAMES", frames["n"], flush=True)

pm.view = view
main(["view", sys.argv[1]])
"""


@pytest.fixture(scope="module")
def display():
    for num in range(90, 110):
        if not Path(f"/tmp/.X11-unix/X{num}").exists() and not Path(f"/tmp/.X{num}-lock").exists():
            break
    proc = subprocess.Popen(["Xvfb", f":{num}", "-screen", "0", "1024x768x24"],
                            stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    t0 = time.monotonic()
    while not Path(f"/tmp/.X11-unix/X{num}").exists() and time.monotonic() - t0 < 10:
        time.sleep(0.05)
    yield f":{num}"
    proc.terminate()
    proc.wait(timeout=10)


def test_view_replays_a_result_in_the_viewer(tmp_path, display):
    d = tmp_path / "r"
    r = subprocess.run([sys.executable, "-m", "lindelta", "simulate",
                        str(Path(__file__).resolve().parents[1] / "examples" / "paper_ctc.toml"),
                        "--out", str(d), "--set", "simulation.duration=1"],
                       capture_output=True, text=True, timeout=120)
    assert r.returncode == 0, r.stderr
    env = dict(os.environ, DISPLAY=display)
    env.pop("WAYLAND_DISPLAY", None)
    # through the CLI command, which ends the process itself after the replay
    # (the viewer can crash during interpreter teardown, mujoco#1265)
    r = subprocess.run([sys.executable, "-c", DRIVER, str(d)], capture_output=True, text=True,
                       timeout=120, env=env)
    if "cannot start" in r.stderr or "cannot open a window" in r.stderr:
        pytest.skip(f"no OpenGL on this virtual display: {r.stderr.strip()[-200:]}")
    if r.returncode < 0 and "FRAMES" not in r.stdout:
        # the virtual display's OpenGL stack died before any replay (not lindelta)
        pytest.skip(f"the viewer crashed in this OpenGL stack (signal {-r.returncode})")
    assert r.returncode == 0, r.stderr
    assert "FRAMES 200" in r.stdout
