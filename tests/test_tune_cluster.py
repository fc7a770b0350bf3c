"""lindelta tune on the same executors as compare and sweep: local worker
processes and a Dask cluster (``--scheduler``) give the same trials and the
same best gains for the same seed; a missing Dask or a bad address is a
clear one-line error before anything is written."""

from __future__ import annotations

import csv

import pytest

from lindelta.cli import main
from lindelta.compare.tune import run_tune
from lindelta.errors import LindeltaError

# ADRC on the printer-sized robot (gravity along -Z): two bandwidths to tune,
# a 0.3 kg payload its nominal masses do not know, from rest 8 mm off a set point
TUNE = """
[tune]
metric = "ise"
seed = 11
maxiter = 3
popsize = 4
[tune.bounds]
omega_c = [10.0, 60.0]
omega_o = [100.0, 400.0]
[base.robot]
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
rod_radius = 0.003
parallelogram_width = 0.04
[base.controller]
type = "adrc"
omega_c = 30.0
omega_o = 150.0
[base.plant]
type = "rigid-rod"
[base.trajectory]
type = "hold"
point = [0.0, 0.0, 0.35]
[base.simulation]
duration = 0.5
start = [0.008, 0.0, 0.35]
[scenario]
payload = 0.3
"""


def trials(path):
    with open(path, newline="") as fh:
        return [(r["omega_c"], r["omega_o"], r["ise"], r["complete"]) for r in csv.DictReader(fh)]


def test_tune_on_a_dask_cluster_gives_the_local_workers_gains(tmp_path):
    distributed = pytest.importorskip("dask.distributed")
    cfg = tmp_path / "tune.toml"
    cfg.write_text(TUNE)
    local = run_tune(cfg, tmp_path / "local", workers=2, progress=False)
    with distributed.LocalCluster(n_workers=2, threads_per_worker=1, processes=True,
                                  host="127.0.0.1", dashboard_address=":0") as cluster:
        dask = run_tune(cfg, tmp_path / "dask", progress=False,
                        scheduler=cluster.scheduler_address)
    assert local["executor"] == "local worker processes"
    assert dask["executor"] == "the Dask cluster"
    # a real search: 4 generations of 8 candidates, all run, the best one inside the bounds
    assert local["n_trials"] == dask["n_trials"] == 32
    assert 10.0 <= local["best"]["omega_c"] <= 60.0 and 100.0 <= local["best"]["omega_o"] <= 400.0
    # the same seed: the same candidates in the same order, the same scores, the same gains
    assert dask["best"] == local["best"] and dask["best_value"] == local["best_value"]
    assert trials(tmp_path / "dask" / "trials.csv") == trials(tmp_path / "local" / "trials.csv")
    assert (tmp_path / "dask" / "best.toml").read_text() == \
        (tmp_path / "local" / "best.toml").read_text()


def test_tune_without_dask_names_the_extra(tmp_path, monkeypatch):
    import builtins

    real_import = builtins.__import__

    def no_dask(name, *a, **k):
        if name.startswith(("dask", "distributed")):
            raise ImportError(f"No module named {name!r}")
        return real_import(name, *a, **k)

    cfg = tmp_path / "tune.toml"
    cfg.write_text(TUNE)
    monkeypatch.setattr(builtins, "__import__", no_dask)
    with pytest.raises(LindeltaError, match=r'--scheduler needs Dask, which is not installed: '
                                            r'pip install "lindelta\[cluster\]"'):
        run_tune(cfg, tmp_path / "o", scheduler="tcp://127.0.0.1:1", progress=False)
    assert not (tmp_path / "o").exists()


def test_tune_cli_takes_scheduler_and_refuses_a_tls_address(tmp_path, capsys):
    cfg = tmp_path / "tune.toml"
    cfg.write_text(TUNE)
    rc = main(["tune", str(cfg), "--out", str(tmp_path / "o"), "--scheduler",
               "tls://10.0.0.1:8786"])
    err = capsys.readouterr().err
    assert rc == 2 and err.startswith("lindelta: error: ") and err.count("\n") == 1
    assert "--scheduler 'tls://10.0.0.1:8786': lindelta connects to a Dask scheduler over " \
           "tcp:// only" in err
    assert not (tmp_path / "o").exists()
