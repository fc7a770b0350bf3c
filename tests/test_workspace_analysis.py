"""Workspace analysis (issue 11, item 2) and the `workspace` and `cycle` commands."""

import json
import math
from pathlib import Path

import numpy as np
import pytest

import lindelta as ld
from lindelta import _kernels as K
from lindelta import kinematics as kin
from lindelta.cli import main
from lindelta.workspace import analyse, evaluate_points, inscribed_cylinder

ROOT = Path(__file__).resolve().parents[1]
PRINTER = ld.RobotParams(a=0.12, c=0.02, d=0.03, L=0.25, z_min=0.25, z_max=0.45, m_p=0.1,
                         m_s=0.15, m_l=0.02, gravity=(0, 0, -9.81), rod_radius=0.003,
                         parallelogram_width=0.04)
LIMITED = PRINTER.replace(q_min=0.0, q_max=0.3, joint_incline_max_deg=60.0, rail_radius=0.01)


@pytest.fixture(scope="module")
def maps():
    return analyse(LIMITED, 60_000)


def test_the_fast_maps_kernel_agrees_with_the_check():
    rng = np.random.default_rng(4)
    P = np.column_stack([rng.uniform(-0.2, 0.2, 20000), rng.uniform(-0.2, 0.2, 20000),
                         rng.uniform(0.2, 0.5, 20000)])
    codes, cond, vel, frc = evaluate_points(LIMITED, P)
    ref, ref_cond = K.classify_points(LIMITED.packed_workspace, P, 100.0)
    assert (codes == ref).all()
    inside = codes == K.PATH_OK
    np.testing.assert_allclose(cond[inside], ref_cond[inside], rtol=1e-9)
    # capabilities against numpy, and the worst direction against sampled directions
    dirs = rng.normal(size=(4000, 3))
    dirs /= np.linalg.norm(dirs, axis=1)[:, None]
    for k in np.where(inside)[0][:40]:
        J = kin.jacobian(LIMITED, P[k])
        Jit = np.linalg.inv(J).T
        for a in range(3):
            e = np.eye(3)[a]
            assert math.isclose(vel[k, a], 1 / np.abs(J @ e).max(), rel_tol=1e-9)
            assert math.isclose(frc[k, a], 1 / np.abs(Jit @ e).max(), rel_tol=1e-9)
        v_dirs = 1 / np.abs(dirs @ J.T).max(axis=1)
        f_dirs = 1 / np.abs(dirs @ Jit.T).max(axis=1)
        assert vel[k, 3] <= v_dirs.min() * (1 + 1e-9) and vel[k, 3] > 0.98 * v_dirs.min()
        assert frc[k, 3] <= f_dirs.min() * (1 + 1e-9) and frc[k, 3] > 0.98 * f_dirs.min()


def test_volume_against_monte_carlo(maps):
    """The grid volume against an independent Monte Carlo estimate through
    check_point (50 000 uniform points in a box that holds the workspace)."""
    rng = np.random.default_rng(5)
    n = 50_000
    box = np.array([[-0.25, 0.25], [-0.25, 0.25], [LIMITED.z_min, LIMITED.z_max]])
    P = rng.uniform(box[:, 0], box[:, 1], (n, 3))
    frac = np.mean([kin.check_point(LIMITED, p).ok for p in P[:5000]])
    frac_all = kin.in_workspace(LIMITED, P).mean()
    assert abs(frac - frac_all) < 0.02
    vol_mc = frac_all * np.prod(box[:, 1] - box[:, 0])
    sigma = math.sqrt(frac_all * (1 - frac_all) / n) * np.prod(box[:, 1] - box[:, 0])
    assert abs(maps.summary["volume_m3"] - vol_mc) < max(4 * sigma, 0.03 * vol_mc)
    ext = maps.summary["extent_m"]
    inside = P[kin.in_workspace(LIMITED, P)]
    for k, ax in enumerate("xyz"):
        assert ext[ax][0] <= inside[:, k].min() + 0.01 and ext[ax][1] >= inside[:, k].max() - 0.01


def test_inscribed_cylinder_is_inside_and_largest(maps):
    cyl = maps.summary["cylinder"]
    r, z0, z1 = cyl["radius_m"], cyl["z_low_m"], cyl["z_high_m"]
    assert r > 0.02 and z1 > z0
    th = np.linspace(0, 2 * np.pi, 720, endpoint=False)
    for z in np.linspace(z0, z1, 7):
        ring = np.column_stack([0.999 * r * np.cos(th), 0.999 * r * np.sin(th), np.full(th.size, z)])
        assert kin.in_workspace(LIMITED, ring).all()
    # a little wider fails somewhere along its height, or the cylinder could
    # not grow in volume: a 2 % wider one over the same heights leaves
    wider = []
    for z in np.linspace(z0, z1, 7):
        ring = np.column_stack([1.02 * r * np.cos(th), 1.02 * r * np.sin(th), np.full(th.size, z)])
        wider.append(kin.in_workspace(LIMITED, ring).all())
    assert not all(wider)
    # without a stroke the disc does not depend on z: the whole height
    full = inscribed_cylinder(PRINTER, n_z=5)
    assert math.isclose(full["height_m"], PRINTER.z_max - PRINTER.z_min)


def test_paper_robot_disc():
    """The paper's robot: an inscribed cylinder of radius 168 mm over its whole
    height (the figure the docs and the README quote)."""
    cyl = inscribed_cylinder(ld.RobotParams.paper(), n_z=3)
    assert 0.165 < cyl["radius_m"] < 0.171
    assert math.isclose(cyl["height_m"], 0.511, rel_tol=1e-9)


def test_workspace_command(tmp_path, capsys):
    out = tmp_path / "ws"
    assert main(["workspace", str(ROOT / "examples" / "printer_delta.toml"), "--out", str(out),
                 "--points", "2e4"]) == 0                 # as the help writes it
    doc = json.loads((out / "workspace.json").read_text())
    assert 0.8 * 20_000 <= doc["workspace"]["grid"]["points"] <= 1.25 * 20_000
    assert doc["complete"] and doc["workspace"]["volume_m3"] > 0
    assert doc["robot"]["q_max"] == 0.34 and doc["robot"]["rail_radius"] == 0.01
    for name in ("workspace_xy.png", "workspace_xz.png", "workspace_3d.png"):
        assert (out / name).stat().st_size > 20_000
    assert "largest vertical cylinder" in capsys.readouterr().out
    # a second run is refused without --force; a bad robot names file and key
    assert main(["workspace", str(ROOT / "examples" / "printer_delta.toml"), "--out",
                 str(out), "--points", "20000"]) == 2
    bad = tmp_path / "bad.toml"
    bad.write_text("[robot]\nL = 250.0\na = 120.0\nz_min = 250.0\nz_max = 450.0\n")
    assert main(["workspace", str(bad), "--out", str(tmp_path / "w2")]) == 2
    err = capsys.readouterr().err
    assert err.startswith("lindelta: error:") and "bad.toml" in err and "SI units" in err
    with pytest.raises(SystemExit) as exc:          # not a whole number: argparse says so
        main(["workspace", str(bad), "--out", str(tmp_path / "w3"), "--points", "2.5e3x"])
    assert exc.value.code == 2
    assert "--points: must be a whole number such as 200000 or 2e5, got '2.5e3x'" in \
        capsys.readouterr().err


def test_cycle_command(tmp_path, capsys):
    cfg = tmp_path / "cyc.toml"
    text = (ROOT / "examples" / "printer_delta.toml").read_text()
    cfg.write_text(text.replace("payloads = [0.0, 0.05, 0.1, 0.2]", "payloads = [0.0, 0.3]"))
    out = tmp_path / "cy"
    assert main(["cycle", str(cfg), "--out", str(out)]) == 0
    doc = json.loads((out / "cycle.json").read_text())
    rows = doc["table"]
    assert [r["payload_kg"] for r in rows] == [0.0, 0.3]
    assert rows[1]["cycle_time_s"] > rows[0]["cycle_time_s"]
    for r in rows:
        assert math.isclose(r["picks_per_minute"], 60 / r["cycle_time_s"])
    assert doc["warnings"] and "scaled by" in doc["warnings"][0]
    size = doc["limiting_case"]["sizing"]["axes"]
    assert all(a["peak_force_N"] <= 40.0 * 1.001 for a in size)
    assert "peak_torque_Nm" in size[0] and "within_rated_curve" in size[0]
    table = (out / "cycle_table.md").read_text()
    assert "| payload (kg) | cycle time (s) | picks per minute |" in table
    assert "scaled by" in capsys.readouterr().out
    for name in ("cycle_vs_payload.png", "cycle_forces.png", "cycle_sizing.png"):
        assert (out / name).stat().st_size > 20_000
    ts = np.loadtxt(out / "cycle_timeseries.csv", delimiter=",", skiprows=1)
    assert ts.shape[1] == 13 and np.abs(ts[:, 10:]).max() <= 40.0 * 1.001
    bad = tmp_path / "bad.toml"
    bad.write_text("[robot]\n[actuators]\nforce_limit = 10.0\n[cycle]\nspan = 0.1\n")
    assert main(["cycle", str(bad), "--out", str(tmp_path / "c2")]) == 2
    err = capsys.readouterr().err
    assert "speed_limit" in err and "[actuators]" in err
    bad.write_text("[robot]\n[actuators]\nforce_limit = 10.0\nspeed_limit = 3000\n")
    assert main(["cycle", str(bad), "--out", str(tmp_path / "c4")]) == 2
    err = capsys.readouterr().err
    assert "speed_limit: 3000 m/s" in err and "looks like mm/s" in err and not (tmp_path / "c4").exists()
    bad.write_text("[robot]\n[actuators]\nforce_limit = 10.0\nspeed_limit = 1.0\n[cycel]\n")
    assert main(["cycle", str(bad), "--out", str(tmp_path / "c3")]) == 2
    assert "did you mean [cycle]" in capsys.readouterr().err


@pytest.mark.parametrize("gravity, text", [
    ((0.0, 0.0, -9.81), "gravity (0, 0, -9.81) m/s^2, drawn down"),
    ((0.0, 0.0, 9.81), "gravity (0, 0, 9.81) m/s^2, drawn down"),     # hanging: +z drawn down
    ((0.0, -9.81, 0.0), "across the slice (a horizontal slice)"),      # the paper's robot
    ((9.81, 0.0, 0.0), "in the slice's plane"),
    ((0.0, -6.0, -6.0), "oblique to the slice"),
    ((0.0, 0.0, 0.0), "no gravity"),
])
def test_the_xz_slice_says_how_it_stands_against_gravity(gravity, text):
    from lindelta.workspace import _gravity_text

    assert text in _gravity_text(ld.RobotParams(gravity=gravity))


@pytest.mark.parametrize("gravity, z_down", [((0.0, 0.0, -9.81), False),   # a printer
                                             ((0.0, 0.0, 9.81), True),     # a hanging robot
                                             ((0.0, 0.0, 0.0), False)])
def test_the_xz_slice_draws_gravity_down(tmp_path, monkeypatch, gravity, z_down):
    """The XZ panels put +z up when gravity is along -z and down when the
    robot hangs (gravity along +z); the figure says which in its title."""
    import lindelta.io as io

    figs = {}
    saved = io.atomic_savefig

    def keep(fig, path, **kw):
        figs[Path(path).name] = [(ax.yaxis_inverted(), ax.get_ylabel(), ax.get_title())
                                 for ax in fig.axes if ax.get_ylabel()]
        figs[Path(path).name + " title"] = fig.get_suptitle()
        return saved(fig, path, **kw)

    monkeypatch.setattr(io, "atomic_savefig", keep)
    from lindelta.workspace import plot

    plot(analyse(PRINTER.replace(gravity=gravity), 4_000), tmp_path)
    panels = figs["workspace_xz.png"]
    assert len(panels) == 3 and all(label.startswith("z (mm") for _, label, _ in panels)
    assert [inv for inv, _, _ in panels] == [z_down] * 3
    title = figs["workspace_xz.png title"]
    assert ("drawn down" in title) == (np.linalg.norm(gravity) > 0), title
    # the XY slice is a plan view: never inverted
    assert not any(inv for inv, _, _ in figs["workspace_xy.png"])
