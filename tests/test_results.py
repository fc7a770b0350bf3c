"""One result layout: results.json of simulate and reproduce, the loader, strict
JSON for incomplete runs, and `lindelta plot` / `simulate --plots` on a robot
that is not the paper's; the per-pixel decimation against a brute-force count."""

import json
import math

import numpy as np
import pytest
from PIL import Image

from lindelta import ComputedTorque, Helix, Hold, MassSplitModel, RobotParams, simulate
from lindelta.cli import main
from lindelta.errors import OutputError
from lindelta.experiments import plots
from lindelta.experiments.outputs import write_timeseries_csv
from lindelta.experiments.results import (FORMAT_VERSION, dumps, load_run, results_document,
                                          run_entry, write_results)
from lindelta.plants import make_plant
from lindelta.simulation import SimResult

PRINTER = dict(a=0.12, c=0.02, d=0.03, L=0.25, z_min=0.25, z_max=0.45, m_p=0.1, m_s=0.15,
               m_l=0.02, gravity=(0, 0, -9.81), rod_radius=0.003, parallelogram_width=0.04)

PRINTER_TOML = """
[robot]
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

[trajectory]
type = "hold"
point = [0.01, 0.0, 0.3]

[controller]
type = "ctc"
kp = 1500.0
kv = 200.0

[plant]
type = "rigid-rod"

[simulation]
duration = 0.3
"""


def _strict(text):
    """json.loads that refuses NaN and infinities (as strict parsers do)."""
    def bad(name):
        raise ValueError(f"non-standard JSON constant {name}")
    return json.loads(text, parse_constant=bad)


@pytest.fixture(scope="module")
def printer_run(tmp_path_factory):
    d = tmp_path_factory.mktemp("printer")
    cfg = d / "printer.toml"
    cfg.write_text(PRINTER_TOML)
    out = d / "run"
    assert main(["simulate", str(cfg), "--out", str(out), "--plots", "--zoom", "0.05,0.3"]) == 0
    return out


def test_simulate_writes_format_2_that_the_loader_reads_back(printer_run):
    doc = _strict((printer_run / "results.json").read_text())
    assert (doc["format"], doc["format_version"], doc["kind"]) == ("lindelta-results",
                                                                   FORMAT_VERSION, "simulate")
    rd = load_run(printer_run)
    assert rd.complete and rd.kind == "simulate" and list(rd.runs) == ["ctc"]
    run = rd.run()
    assert run.robot == RobotParams(**PRINTER)  # the run's own robot, not Table I
    s = run.load()
    assert s.t.size == 301 and s.q.shape == s.p.shape == s.f.shape == (301, 3)
    # the metrics recorded agree with the samples read back
    e = s.p_ref - s.p
    rmse = np.sqrt(np.mean(e ** 2, axis=0))
    np.testing.assert_allclose([run.metrics["rmse_m"][a] for a in "xyz"], rmse, rtol=1e-9)
    assert run.metrics["max_abs_force_n"] == pytest.approx(np.abs(s.f).max(), rel=1e-9)
    np.testing.assert_allclose(s.p_ref[-1], [0.01, 0.0, 0.3], atol=1e-12)
    assert run.labels() == {"run": "CTC", "controller": "CTC (mass-split model, w = 0.5)",
                            "plant": "rigid-rod", "trajectory": "hold", "gravity": "-Z"}


def test_simulate_plots_are_the_runs_own(printer_run):
    for name in plots.FIGURE_NAMES:
        with Image.open(printer_run / f"{name}.png") as im:
            assert im.format == "PNG" and im.size[0] >= 1000
    # the labels come from the run: hold trajectory, gravity along -Z, rigid-rod plant
    info = plots.PlotInfo.from_run_dir(load_run(printer_run))
    assert (info.trajectory, info.plant) == ("hold", "rigid-rod")
    sub = plots._subtitle(info, {"ctc": None})
    assert "hold trajectory" in sub and "gravity along -Z" in sub and "rigid-rod" in sub
    series = {"ctc": load_run(printer_run).run().load()}
    fig = plots.fig_task_errors(series, info, zoom=(0.05, 0.3))
    ax = fig.axes[1]  # zoom column, top row
    assert ax.get_xlim() == pytest.approx((0.05, 0.3))
    # the zoom column's own scale: the samples of the window fit, the start does not matter
    y = (series["ctc"].p_ref - series["ctc"].p)[:, 0] * 1e3
    w = (series["ctc"].t >= 0.05)
    lo, hi = ax.get_ylim()
    assert lo <= y[w].min() and y[w].max() <= hi and (hi - lo) < 1.2 * np.ptp(y[w]) + 1e-9


def test_plot_command_on_a_simulate_and_a_reproduce_directory(printer_run, tmp_path, capsys):
    out = tmp_path / "figs"
    assert main(["plot", str(printer_run), "--out", str(out)]) == 0
    assert sorted(p.name for p in out.glob("*.png")) == sorted(
        f"{n}.png" for n in plots.FIGURE_NAMES)
    # a second time is refused without --force (it is a lindelta output directory)
    assert main(["plot", str(printer_run), "--out", str(out)]) == 2
    assert "already holds lindelta results" in capsys.readouterr().err
    assert main(["plot", str(printer_run), "--out", str(out), "--force"]) == 0
    for bad in ("1", "2,1", "a,b", "0,inf"):
        assert main(["plot", str(printer_run), "--out", str(out), "--force", "--zoom", bad]) == 2
        assert "--zoom" in capsys.readouterr().err
    # --zoom without --plots on simulate is refused before anything runs
    assert main(["simulate", str(printer_run.parent / "printer.toml"), "--out",
                 str(tmp_path / "z"), "--zoom", "0,1"]) == 2
    assert not (tmp_path / "z").exists()


def test_gravity_decides_up_in_the_3d_view():
    t = np.linspace(0, 1, 50)
    p = np.column_stack([0.01 * np.sin(t), 0.01 * np.cos(t), 0.3 + 0.01 * t])
    z = np.zeros_like(p)
    res = SimResult(t=t, q=z, qd=z, q_ref=z, qd_ref=z, qdd_ref=z, p=p, p_ref=p, f=z)
    for g, vert, inverted in (((0, -9.81, 0), "y", False), ((0, 0, -9.81), "z", False),
                              ((0, 0, 9.81), "z", True), ((9.81, 0, 0), "x", True)):
        fig = plots.fig_trajectory({"ctc": res}, plots.PlotInfo(gravity=g))
        ax3 = fig.axes[0]
        assert plots._vertical(g) == (vert, inverted)
        assert bool(getattr(ax3, f"{vert}axis_inverted")()) is inverted, g
        assert f"g along {'+' if inverted else '-'}{vert.upper()}" in ax3.get_title()


def test_incomplete_run_writes_null_never_nan(tmp_path):
    """Finding 17: a run that stopped before its first sample has no RMSE and no
    largest force; results.json says null (strict JSON), and the loader reads it."""
    e = np.empty((0, 3))
    res = SimResult(t=np.empty(0), q=e, qd=e, q_ref=e, qd_ref=e, qdd_ref=e, p=e, p_ref=e, f=e,
                    complete=False, message="plant diverged at t = 0 s")
    write_timeseries_csv(tmp_path / "timeseries.csv", res, run="ctc", plant="rigid-rod")
    entry = run_entry(res, {"controller": {"type": "ctc"}}, "timeseries.csv")
    assert math.isnan(entry["metrics"]["max_abs_force_n"])  # what run_metrics computes
    doc = results_document("simulate", {"ctc": entry}, "rigid-rod", False,
                           message=res.message, limit=math.inf)
    write_results(tmp_path / "results.json", doc)
    text = (tmp_path / "results.json").read_text()
    assert "NaN" not in text and "Infinity" not in text
    back = _strict(text)
    m = back["runs"]["ctc"]["metrics"]
    assert m["max_abs_force_n"] is None and m["rmse_m"] == {"x": None, "y": None, "z": None}
    assert back["limit"] is None and back["complete"] is False
    rd = load_run(tmp_path)
    assert not rd.complete and rd.run().load().t.size == 0
    assert "diverged" in rd.run().message
    with pytest.raises(ValueError):  # the writer's json refuses what jsonable missed
        json.dumps({"x": math.nan}, allow_nan=False)
    assert dumps({"x": [np.float64("nan"), 1.0]}) == '{\n  "x": [\n    null,\n    1.0\n  ]\n}\n'


def test_loader_reads_the_unversioned_layouts_of_0_1(tmp_path):
    robot = RobotParams(**PRINTER)
    res = simulate(make_plant("rigid-rod", robot), ComputedTorque(MassSplitModel(robot, 0.5),
                                                                   1500, 200),
                   Hold((0.0, 0.0, 0.3)), 0.05)
    sim = tmp_path / "sim"
    sim.mkdir()
    write_timeseries_csv(sim / "timeseries.csv", res)
    (sim / "results.json").write_text(json.dumps({
        "lindelta_version": "0.1.0", "plant": "rigid-rod", "complete": True, "message": "",
        "run": {"rmse_m": {"x": 1e-4, "y": 2e-4, "z": 3e-4}},
        "config": {"robot": robot.to_dict(), "controller": {"type": "ctc"},
                   "trajectory": {"type": "hold"}}}))
    rd = load_run(sim)
    assert rd.format_version == 1 and rd.kind == "simulate" and list(rd.runs) == ["ctc"]
    assert rd.run().robot == robot and rd.run().metrics["rmse_m"]["z"] == 3e-4
    np.testing.assert_allclose(rd.run().load().q, res.q, rtol=1e-11)

    rep = tmp_path / "rep"
    rep.mkdir()
    write_timeseries_csv(rep / "timeseries_pid.csv", res)
    (rep / "results.json").write_text(json.dumps({
        "plant": "mujoco", "complete": False,
        "runs": {"pid": {"complete": False, "message": "stopped", "n_samples": 51}},
        "config": {"runs": {"pid": {"robot": robot.to_dict(), "controller": {"type": "pid"}}}}}))
    rd = load_run(rep)
    assert rd.kind == "reproduce" and rd.plant == "mujoco" and not rd.run("pid").complete
    assert rd.run("pid").robot == robot and rd.run("pid").load().t.size == res.t.size


@pytest.mark.parametrize("content, match", [
    ("not json", "cannot read"), ("[1, 2]", "not a JSON object"),
    ('{"format_version": 99, "runs": {}}', "upgrade lindelta"),
    ('{"format_version": "2"}', "not a version"),
])
def test_loader_refuses_what_it_cannot_read(tmp_path, content, match):
    (tmp_path / "results.json").write_text(content)
    with pytest.raises(OutputError, match=match):
        load_run(tmp_path)


def test_loader_names_a_missing_directory_file_and_run(tmp_path):
    with pytest.raises(OutputError, match="does not exist"):
        load_run(tmp_path / "nowhere")
    with pytest.raises(OutputError, match="no results.json"):
        load_run(tmp_path)
    other = tmp_path / "cmp"
    other.mkdir()
    (other / "compare.json").write_text("{}")
    with pytest.raises(OutputError, match=r"output of 'lindelta compare' \(compare.json\), "
                                          r"which keeps no time series.*overview.png"):
        load_run(other)
    write_results(tmp_path / "results.json", results_document(
        "simulate", {"ctc": {"complete": True, "timeseries": "gone.csv"}}, "rigid-rod", True))
    rd = load_run(tmp_path)
    with pytest.raises(OutputError, match="no run 'pid'; its runs: ctc"):
        rd.run("pid")
    with pytest.raises(OutputError, match="'gone.csv' is missing"):
        rd.run("ctc").load()


# --------------------------------------------------------------------------- #
# decimation per pixel: the drawn samples keep every column's extremes


def _column_extremes(t, y, t0, t1, n_px):
    """Brute force: min and max of y in each pixel column of [t0, t1]."""
    out = {}
    for ti, yi in zip(t, y):
        if t0 <= ti < t1:
            k = int((ti - t0) / (t1 - t0) * n_px)
            lo, hi = out.get(k, (np.inf, -np.inf))
            out[k] = (min(lo, yi), max(hi, yi))
    return out


@pytest.mark.parametrize("seed", range(4))
def test_decimate_keeps_each_columns_first_last_min_and_max(seed):
    rng = np.random.default_rng(seed)
    n, n_px = 5000, 97
    t = np.sort(rng.uniform(0, 10, n))
    y = np.cumsum(rng.normal(size=n)) + 5 * (rng.random(n) < 0.002)  # walk with spikes
    t0, t1 = 1.3, 8.9
    td, yd = plots.decimate(t, y, t0, t1, n_px)
    assert td.size <= 4 * n_px + 8 and np.all(np.diff(td) >= 0)
    full = _column_extremes(t, y, t0, t1, n_px)
    kept = _column_extremes(td, yd, t0, t1, n_px)
    assert kept.keys() == full.keys()
    for k in full:
        assert kept[k] == full[k], k
    # the line reaches both edges: a sample on or beyond each
    assert td[0] <= t0 and td[-1] >= t1
    # short series are returned whole
    ts, ys = plots.decimate(t[:50], y[:50], 0, 10, n_px)
    assert ts.size == 50


def test_decimated_figure_looks_like_the_full_one(monkeypatch):
    """The same figure drawn from every sample and from the decimated ones: the
    pixels that differ are a tiny fraction (antialiasing at joins only)."""
    t = np.linspace(0, 10, 20001)
    y = np.column_stack([np.sin(7 * t) * np.exp(-t / 4), np.sin(50 * t) * 0.1,
                         np.sign(np.sin(3 * t))]) * 1e-3
    z = np.zeros_like(y)
    res = SimResult(t=t, q=z, qd=z, q_ref=y, qd_ref=z, qdd_ref=z, p=z, p_ref=y, f=y)

    def pixels(fig):
        fig.canvas.draw()
        return np.asarray(fig.canvas.buffer_rgba())[:, :, :3].astype(int)

    info = plots.PlotInfo(plant="test", trajectory="test")
    dec = pixels(plots.fig_task_errors({"ctc": res}, info, zoom=(2, 4)))
    monkeypatch.setattr(plots, "decimate", lambda t, y, a, b, n: (t, y))
    full = pixels(plots.fig_task_errors({"ctc": res}, info, zoom=(2, 4)))
    differ = np.any(np.abs(dec - full) > 48, axis=2)
    assert differ.mean() < 2e-3, differ.mean()


def test_thin_path_keeps_every_point_within_tol():
    rng = np.random.default_rng(3)
    pts = np.cumsum(rng.normal(scale=0.01, size=(3000, 3)), axis=0)
    tol = 0.05
    kept = plots.thin_path(pts, tol)
    assert 10 < kept.shape[0] < pts.shape[0] / 3
    assert np.array_equal(kept[0], pts[0]) and np.array_equal(kept[-1], pts[-1])
    # every dropped point is within tol of the last kept point before it
    idx = [int(np.flatnonzero(np.all(pts == k, axis=1))[0]) for k in kept]
    for a, b in zip(idx[:-1], idx[1:]):
        d = np.linalg.norm(pts[a:b] - pts[a], axis=1)
        assert d.max() <= tol + 1e-12


def test_a_reused_figure_draws_the_same_pixels_as_a_new_one():
    rob = RobotParams(**PRINTER)
    res = simulate(make_plant("rigid-rod", rob), ComputedTorque(MassSplitModel(rob, 0.5), 1500,
                                                                 200), Hold((0.0, 0.01, 0.3)), 0.2)
    other = simulate(make_plant("rigid-rod", RobotParams.paper()), ComputedTorque(MassSplitModel(RobotParams.paper(),
                                                                             0.5), 1500, 200),
                     Helix.paper(), 0.4)
    info = plots.PlotInfo(gravity=rob.gravity)

    def pixels(fig):
        fig.canvas.draw()
        return np.asarray(fig.canvas.buffer_rgba()).copy()

    first = plots.fig_joint_errors({"pid": other}, info, zoom=(0.1, 0.4))
    reused = pixels(plots.fig_forces({"ctc": res}, info, zoom=(0.05, 0.2), reuse=first))
    fresh = pixels(plots.fig_forces({"ctc": res}, info, zoom=(0.05, 0.2)))
    assert np.array_equal(reused, fresh)


def test_png_writer_is_lossless_against_pillow(tmp_path):
    rng = np.random.default_rng(5)
    img = rng.integers(0, 256, size=(37, 53, 3), dtype=np.uint8)
    img[:10] = 255  # flat rows, as in a figure
    data = plots.png_bytes(img, dpi=130)
    path = tmp_path / "x.png"
    path.write_bytes(data)
    with Image.open(path) as im:
        im.load()
        assert im.mode == "RGB" and im.size == (53, 37)
        assert im.info["dpi"][0] == pytest.approx(130, abs=0.01)
        np.testing.assert_array_equal(np.asarray(im), img)
