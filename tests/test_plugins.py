"""Plug-ins by name (docs/plugins.md): a file next to the config, a package
installed in the environment (a distribution with a ``lindelta.plugins``
entry point), and ``--plugin``, through simulate, sweep (local workers and
Dask), compare and tune; what is refused, and when.

Every command runs in a fresh process (``python -m lindelta``): a plug-in
registers its classes for the life of the process that loaded it."""

from __future__ import annotations

import hashlib
import json
import os
import subprocess
import sys
import textwrap
from pathlib import Path

import pytest

SRC = Path(__file__).resolve().parents[1] / "src"

#: a trajectory plug-in: pure numpy, so that no test waits for a compiler
CIRCLE = textwrap.dedent('''
    import numpy as np
    from lindelta.schema import Field, Schema, real, vec3
    from lindelta.trajectories import Trajectory
    from lindelta.trajectories.base import as_times


    class Circle(Trajectory):
        name = "test-circle"
        summary = "a horizontal circle (a test plug-in)"
        schema = Schema(centre=Field(vec3(), [0.0, 0.0, 0.3411], "m", "centre"),
                        radius=Field(real(positive=True), 0.01, "m", "radius"),
                        period=Field(real(positive=True), 2.0, "s", "time of one turn"))

        def evaluate(self, t):
            t = as_times(t)
            w = 2 * np.pi / self.period
            c, r = np.asarray(self.centre), self.radius
            s, k = np.sin(w * t), np.cos(w * t)
            z = np.zeros_like(t)
            p = np.stack([c[0] + r * k, c[1] + r * s, c[2] + z], axis=1)
            pd = np.stack([-r * w * s, r * w * k, z], axis=1)
            pdd = np.stack([-r * w * w * k, -r * w * w * s, z], axis=1)
            return p, pd, pdd
''')

#: the installed package's trajectory: a slow climb from the helix's start
DRIFT = textwrap.dedent('''
    import numpy as np
    from lindelta.schema import Field, Schema, real
    from lindelta.trajectories import Trajectory
    from lindelta.trajectories.base import as_times


    class Drift(Trajectory):
        name = "test-drift"
        summary = "a slow vertical climb (an installed test plug-in)"
        schema = Schema(v=Field(real(), 0.01, "m/s", "climb speed"))

        def evaluate(self, t):
            t = as_times(t)
            z = np.zeros_like(t)
            p = np.stack([z, z, 0.3411 + self.v * t], axis=1)
            return p, np.stack([z, z, z + self.v], axis=1), np.stack([z, z, z], axis=1)
''')

EXPERIMENT = textwrap.dedent('''
    {plugins}
    [trajectory]
    type = "{trajectory}"

    [controller]
    type = "ctc"
    model = "rigid-rod"
    kp = 1500.0
    kv = 200.0

    [plant]
    type = "rigid-rod"

    [simulation]
    duration = 0.2
    start = "reference"
''')


def install_package(site: Path) -> Path:
    """A distribution ``pdpkg`` 0.1 whose ``lindelta.plugins`` entry point
    names ``pdpkg.traj``, as pip would leave it in site-packages."""
    pkg = site / "pdpkg"
    pkg.mkdir(parents=True)
    (pkg / "__init__.py").write_text("")
    (pkg / "traj.py").write_text(DRIFT)
    dist = site / "pdpkg-0.1.dist-info"
    dist.mkdir()
    (dist / "METADATA").write_text("Metadata-Version: 2.1\nName: pdpkg\nVersion: 0.1\n")
    (dist / "entry_points.txt").write_text("[lindelta.plugins]\ndrift = pdpkg.traj\n")
    return site


def lindelta(*args, cwd, site=None, timeout=900):
    env = dict(os.environ)
    env["PYTHONPATH"] = os.pathsep.join([str(SRC)] + ([str(site)] if site else []))
    return subprocess.run([sys.executable, "-m", "lindelta", *map(str, args)], cwd=cwd,
                          env=env, capture_output=True, text=True, timeout=timeout)


def one_line_error(p, *names):
    """Exit status 2, one line on stderr naming each of ``names``, no traceback."""
    lines = [ln for ln in p.stderr.splitlines() if ln.strip()]
    assert p.returncode == 2, (p.returncode, p.stderr)
    assert "Traceback" not in p.stderr, p.stderr
    errors = [ln for ln in lines if ln.startswith("lindelta: error:")]
    assert len(errors) == 1, p.stderr
    for n in names:
        assert n in errors[0], (n, errors[0])
    return errors[0]


@pytest.fixture
def here(tmp_path):
    """A directory with the plug-in file and an experiment that names it."""
    (tmp_path / "circle_traj.py").write_text(CIRCLE)
    (tmp_path / "exp.toml").write_text(EXPERIMENT.format(plugins='plugins = ["./circle_traj.py"]',
                                                         trajectory="test-circle"))
    return tmp_path


def plugins_of(doc_path: Path, key=("provenance", "plugins")):
    doc = json.loads(doc_path.read_text())
    for k in key:
        doc = doc[k]
    return doc


# --------------------------------------------------------------------------- #
# simulate
def test_a_plugin_file_next_to_the_config_runs_and_is_recorded(here):
    p = lindelta("simulate", "exp.toml", "--out", "o", cwd=here)
    assert p.returncode == 0, p.stderr
    doc = json.loads((here / "o" / "results.json").read_text())
    assert doc["complete"] is True
    assert next(iter(doc["runs"].values()))["config"]["trajectory"]["type"] == "test-circle"
    (rec,) = doc["provenance"]["plugins"]
    path = (here / "circle_traj.py").resolve()
    assert rec["path"] == str(path)
    assert rec["sha256"] == hashlib.sha256(path.read_bytes()).hexdigest()
    assert rec["module"].startswith("_lindelta_plugins.circle_traj_")


def test_the_same_file_from_another_directory_is_found_relative_to_the_config(here, tmp_path_factory):
    elsewhere = tmp_path_factory.mktemp("cwd")
    p = lindelta("simulate", here / "exp.toml", "--out", "o", cwd=elsewhere)
    assert p.returncode == 0, p.stderr


def test_an_installed_package_is_found_by_its_entry_point(tmp_path):
    site = install_package(tmp_path / "site")
    (tmp_path / "exp.toml").write_text(EXPERIMENT.format(plugins="", trajectory="test-drift"))
    p = lindelta("simulate", "exp.toml", "--out", "o", cwd=tmp_path, site=site)
    assert p.returncode == 0, p.stderr
    (rec,) = plugins_of(tmp_path / "o" / "results.json")
    assert rec["module"] == "pdpkg.traj"
    assert rec["path"] == str((site / "pdpkg" / "traj.py").resolve())
    # without the distribution the name is unknown, and the message lists the
    # names there are
    p = lindelta("simulate", "exp.toml", "--out", "o2", cwd=tmp_path)
    one_line_error(p, "test-drift", "helix")


def test_the_plugin_option_loads_a_module_or_a_file(here):
    (here / "bare.toml").write_text(EXPERIMENT.format(plugins="", trajectory="test-circle"))
    p = lindelta("--plugin", "./circle_traj.py", "simulate", "bare.toml", "--out", "o",
                 cwd=here)
    assert p.returncode == 0, p.stderr
    env_dir = here / "mods"
    env_dir.mkdir()
    (env_dir / "my_circle.py").write_text(CIRCLE)
    p = lindelta("--plugin", "my_circle", "simulate", "bare.toml", "--out", "o2", cwd=here,
                 site=env_dir)
    assert p.returncode == 0, p.stderr
    assert [r["module"] for r in plugins_of(here / "o2" / "results.json")] == ["my_circle"]


# --------------------------------------------------------------------------- #
# what is refused
@pytest.mark.parametrize("entry,names", [
    ('"no_such_module_xyz"', ["no_such_module_xyz", "no such module"]),
    ('"./missing.py"', ["missing.py", "no such file"]),
    ('"./broken.py"', ["broken.py", "ZeroDivisionError"]),
    ('"./taken.py"', ["taken.py", "trajectory name 'helix' is taken by "
                                  "lindelta.trajectories.helix"]),
    ('3', ["plugins must be a list of module names or .py files"]),
])
def test_a_plugin_that_cannot_be_loaded_is_one_line_before_anything_runs(tmp_path, entry,
                                                                          names):
    (tmp_path / "broken.py").write_text("x = 1 / 0\n")
    (tmp_path / "taken.py").write_text(CIRCLE.replace('"test-circle"', '"helix"'))
    (tmp_path / "exp.toml").write_text(EXPERIMENT.format(plugins=f"plugins = [{entry}]"
                                                         if entry != "3" else "plugins = 3",
                                                         trajectory="helix"))
    (tmp_path / "sweep.toml").write_text(f'plugins = [{entry}]\n' if entry != "3" else
                                         "plugins = 3\n")
    with open(tmp_path / "sweep.toml", "a") as fh:
        fh.write('base = "exp.toml"\n[sweep]\nmode = "grid"\n[sweep.grid]\n'
                 '"controller.kp" = [1000.0, 1500.0]\n')
    for cmd in (["simulate", "exp.toml"], ["sweep", "sweep.toml", "--workers", "2"]):
        p = lindelta(*cmd, "--out", "o", cwd=tmp_path)
        one_line_error(p, *names)
        assert not (tmp_path / "o").exists()  # refused before any output or worker


def test_a_plugin_option_that_cannot_be_loaded_is_one_line(tmp_path):
    p = lindelta("--plugin", "no_such_module_xyz", "simulate", "x.toml", "--out", "o",
                 cwd=tmp_path)
    one_line_error(p, "--plugin", "no_such_module_xyz")


# --------------------------------------------------------------------------- #
# workers
SWEEP = textwrap.dedent('''
    plugins = ["./circle_traj.py"]
    name = "plug-ins"
    base = "exp.toml"

    [sweep]
    mode = "grid"

    [sweep.grid]
    "controller.kp" = [1000.0, 1500.0, 2000.0, 2500.0]
''')


def sweep_records(out: Path) -> list:
    return [json.loads(ln) for ln in (out / "runs.jsonl").read_text().splitlines() if ln]


def test_a_sweep_on_local_workers_loads_the_plugins_in_every_worker(here):
    (here / "sweep.toml").write_text(SWEEP)
    p = lindelta("sweep", "sweep.toml", "--out", "o", "--workers", "2", cwd=here)
    assert p.returncode == 0, p.stderr
    recs = sweep_records(here / "o")
    assert len(recs) == 4 and all(r["complete"] for r in recs), [r["message"] for r in recs]
    sj = json.loads((here / "o" / "sweep.json").read_text())
    assert [r["path"] for r in sj["invocations"][0]["provenance"]["plugins"]] == \
        [str((here / "circle_traj.py").resolve())]


def test_a_sweep_with_an_installed_plugin_and_no_plugins_key(tmp_path):
    site = install_package(tmp_path / "site")
    (tmp_path / "exp.toml").write_text(EXPERIMENT.format(plugins="", trajectory="test-drift"))
    (tmp_path / "sweep.toml").write_text(SWEEP.replace('plugins = ["./circle_traj.py"]', ""))
    p = lindelta("sweep", "sweep.toml", "--out", "o", "--workers", "2", cwd=tmp_path,
                 site=site)
    assert p.returncode == 0, p.stderr
    assert all(r["complete"] for r in sweep_records(tmp_path / "o"))


_SPAWNED = textwrap.dedent('''
    import sys
    from lindelta import plugins
    from lindelta.errors import LindeltaError
    from lindelta.sweep.executors import LocalPool, stream_batches

    if __name__ == "__main__":
        plugins.load("./circle_traj.py")
        try:
            with LocalPool(2, start_method="spawn") as ex:
                list(stream_batches(abs, [1, 2, 3, 4], ex, progress=False))
        except LindeltaError as exc:
            print(exc)
            sys.exit(2)
        print("every job ran")
''')


def test_workers_that_cannot_load_the_plugin_fail_the_sweep(here):
    """The parent loads the plug-in; its workers cannot (here: it refuses to
    load in a child process). The sweep must not end with exit 0 and every
    run refused: it stops, naming the worker and the plug-in.

    Forked workers (the default on Linux) inherit the parent's plug-ins, so
    the sweep command completes there (checked too); workers that start
    afresh (spawned, or Dask's) import them, and that is where it fails."""
    (here / "circle_traj.py").write_text(
        "import multiprocessing\n"
        "if multiprocessing.parent_process() is not None:\n"
        "    raise ImportError('not on this worker')\n" + CIRCLE)
    (here / "sweep.toml").write_text(SWEEP)
    p = lindelta("sweep", "sweep.toml", "--out", "o", "--workers", "2", cwd=here)
    assert p.returncode == 0 and all(r["complete"] for r in sweep_records(here / "o")), p.stderr
    (here / "spawned.py").write_text(_SPAWNED)
    env = dict(os.environ, PYTHONPATH=str(SRC))
    r = subprocess.run([sys.executable, "spawned.py"], cwd=here, env=env, capture_output=True,
                       text=True, timeout=600)
    assert r.returncode == 2, (r.returncode, r.stdout, r.stderr)
    line = r.stdout.strip()
    for name in ("worker process", "circle_traj.py", "not on this worker", "pid"):
        assert name in line, line


def test_sweep_workers_0_runs_in_this_process_like_compare_and_tune(here):
    (here / "sweep.toml").write_text(SWEEP)
    p = lindelta("sweep", "sweep.toml", "--out", "o", "--workers", "0", cwd=here)
    assert p.returncode == 0, p.stderr
    assert len(sweep_records(here / "o")) == 4
    for cmd in ("sweep", "compare", "tune"):
        p = lindelta(cmd, "x.toml", "--out", "o2", "--workers", "-1", cwd=here)
        assert p.returncode == 2 and "--workers: must be an integer >= 0 (0: run in this " \
                                      "process), got -1" in p.stderr, p.stderr


def _has_dask() -> bool:
    try:
        import dask.distributed  # noqa: F401
    except ImportError:
        return False
    return True


@pytest.mark.skipif(not _has_dask(), reason="dask.distributed is not installed")
def test_a_sweep_on_a_dask_cluster_loads_the_plugins_on_its_workers(here, monkeypatch):
    from dask.distributed import LocalCluster

    # the cluster's worker processes import lindelta from this tree
    monkeypatch.setenv("PYTHONPATH", os.pathsep.join([str(SRC), os.environ.get("PYTHONPATH", "")]))
    (here / "sweep.toml").write_text(SWEEP)
    with LocalCluster(n_workers=1, threads_per_worker=1, processes=True,
                      dashboard_address=None) as cluster:
        p = lindelta("sweep", "sweep.toml", "--out", "o", "--scheduler",
                     cluster.scheduler_address, cwd=here)
    assert p.returncode == 0, p.stderr
    recs = sweep_records(here / "o")
    assert len(recs) == 4 and all(r["complete"] for r in recs), [r["message"] for r in recs]


# --------------------------------------------------------------------------- #
# compare and tune
COMPARE = textwrap.dedent('''
    plugins = ["./circle_traj.py"]

    [compare]
    window = 0.05

    [base.plant]
    type = "rigid-rod"

    [base.trajectory]
    type = "test-circle"

    [base.simulation]
    duration = 0.2
    start = "reference"

    [controllers.ctc]
    type = "ctc"
    kp = 1500.0
    kv = 200.0

    [controllers.pid]
    type = "pid"
    kp = 2500.0
    ki = 200.0
    kd = 350.0

    [scenarios.circle]
    description = "the plug-in's circle"
''')

TUNE = textwrap.dedent('''
    plugins = ["./circle_traj.py"]

    [tune]
    metric = "ise"
    seed = 1
    maxiter = 1
    popsize = 2

    [tune.bounds]
    kv = [20.0, 200.0]

    [base.controller]
    type = "ctc"
    model = "rigid-rod"
    kp = 400.0
    kv = 40.0

    [base.plant]
    type = "rigid-rod"

    [base.trajectory]
    type = "test-circle"

    [base.simulation]
    duration = 0.2
    start = "reference"
''')


def test_compare_loads_the_plugins_in_its_workers(here):
    (here / "compare.toml").write_text(COMPARE)
    p = lindelta("compare", "compare.toml", "--out", "o", "--workers", "2", cwd=here)
    assert p.returncode == 0, p.stderr
    recs = [json.loads(ln) for ln in (here / "o" / "runs.jsonl").read_text().splitlines()]
    assert len(recs) == 2 and all(r["complete"] for r in recs), recs
    assert [r["path"] for r in plugins_of(here / "o" / "compare.json", ("plugins",))] == \
        [str((here / "circle_traj.py").resolve())]


def test_tune_loads_the_plugins_in_its_workers(here):
    (here / "tune.toml").write_text(TUNE)
    p = lindelta("tune", "tune.toml", "--out", "o", "--workers", "2", cwd=here)
    assert p.returncode == 0, p.stderr
    doc = json.loads((here / "o" / "tune.json").read_text())
    assert doc["n_failed"] == 0, doc
    assert [r["path"] for r in doc["plugins"]] == [str((here / "circle_traj.py").resolve())]


# --------------------------------------------------------------------------- #
# the registries
def test_names_are_known_without_importing_their_modules():
    code = textwrap.dedent('''
        import sys
        import lindelta.cli as cli
        ap = cli.build_parser()
        for name in cli.COMMANDS:
            cli.command_parser(ap, name) if name not in ("calibrate", "excite", "identify") \\
                else None
        from lindelta.plants import PLANTS
        from lindelta.controllers import CONTROLLERS
        from lindelta.trajectories import TRAJECTORIES
        assert "mujoco" in PLANTS and "pid" in CONTROLLERS and "helix" in TRAJECTORIES
        heavy = sorted(m for m in ("numpy", "numba", "scipy", "mujoco", "matplotlib")
                       if m in sys.modules)
        assert not heavy, heavy
        import lindelta as ld
        assert "simulate" in dir(ld) and "Controller" in dir(ld) and "__version__" in dir(ld)
        assert PLANTS["mujoco"].__module__ == "lindelta.plants.mujoco"   # imported now
        assert ld.PID is CONTROLLERS["pid"] and ld.law is not None
    ''')
    env = dict(os.environ, PYTHONPATH=str(SRC))
    p = subprocess.run([sys.executable, "-c", code], env=env, capture_output=True, text=True,
                       timeout=300)
    assert p.returncode == 0, p.stderr


def test_the_command_table_is_what_the_command_modules_say():
    """Each subcommand's line in ``lindelta --help`` is in the table; a
    module that gives a help of its own gives the same line."""
    import lindelta.cli as cli

    ap = cli.build_parser()
    action = next(a for a in ap._actions if isinstance(a, cli._Commands))
    for name in cli.COMMANDS:
        full = cli.command_parser(ap, name)
        assert full.prog == f"lindelta {name}"
        assert full.get_default("func") is not None, name  # the options are there
    for name, given in action.module_help.items():
        assert given in (None, cli.COMMANDS[name][1]), name


def test_a_registry_resolves_a_declared_name_and_refuses_a_taken_one():
    from lindelta import plugins

    reg = plugins.Registry("widget")
    reg.declare("json-widget", "json")
    assert "json-widget" in reg and reg.declared() == ["json-widget"]

    class Widget:
        name = "json-widget"
        __module__ = "elsewhere"

    with pytest.raises(TypeError, match="widget name 'json-widget' is taken by json"):
        reg.register(Widget)
    with pytest.raises(plugins.PluginError, match="module json was imported but does not "
                                                  "define it"):
        reg["json-widget"]
    with pytest.raises(KeyError):
        reg["nothing"]
