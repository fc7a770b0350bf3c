"""Simulated calibration study: a robot with known errors, measured, fitted,
and checked on a held-out grid (``docs/calibration.md``, "The study")."""

from __future__ import annotations

import math

import numpy as np

from .. import kinematics as kin
from ..params import RobotParams
from .data import check_full, check_probe
from .firmware import FIRMWARE6, KlipperDelta, fit_klipper, klipper_export
from .estimate import fit
from ..geometry import NAMES, Geometry, GeometryErrors
from .plan import plan, workspace_grid


def simulate_full(true: Geometry, q, noise: float, rng) -> np.ndarray:
    """Measured platform positions (N, 3) m: true FK of the commanded sliders
    plus isotropic Gaussian noise of standard deviation ``noise`` (m)."""
    return true.forward(q) + rng.normal(0.0, noise, (np.shape(q)[0], 3))


def simulate_probe(true: Geometry, xy, z_bed: float, noise: float, rng,
                   iters: int = 30) -> np.ndarray:
    """Commanded trigger heights (N,) m at commanded XY points (N, 2): the
    commanded z (nominal IK) at which the true platform reaches the bed,
    plus noise. Solved by fixed-point iteration on the z error."""
    robot = true.robot
    xy = np.asarray(xy, dtype=float)
    zc = np.full(xy.shape[0], z_bed)
    for _ in range(iters):
        q = kin.inverse(robot, np.column_stack([xy, zc]))
        dz = true.forward(q)[:, 2] - z_bed
        zc = zc - dz
        if np.abs(dz).max() < 1e-13:
            break
    return zc + rng.normal(0.0, noise, zc.shape)


def rms(x) -> float:
    x = np.asarray(x)
    return float(math.sqrt(np.mean(x * x)))


def study(robot: RobotParams, seed: int = 0, noise: float = 1e-5, n_full: int = 60,
          n_probe: int = 40, length: float = 1e-3, angle_deg: float = 0.5, errors=None,
          z_bed: float | None = None) -> dict:
    """One run of the study: random true errors, full and probe measurements
    on planned poses, the full-model and the firmware 6-parameter fits, and
    their position errors on a held-out grid.

    The held-out grid (7 x 7 XY, 4 heights) is not the plan's candidate grid.
    The position error of a model is ``|FK_true(IK_model(p)) - p|``: where the
    robot goes when the model commands target p.

    Returns a dict of numbers (m, rad) and the fit results.
    """
    rng = np.random.default_rng(seed)
    true_err = errors if errors is not None else GeometryErrors.random(rng, length, angle_deg)
    true = Geometry(robot, true_err)
    zb = robot.z_max if z_bed is None else z_bed
    out: dict = {"true": true_err}
    grid = workspace_grid(robot, 7, 4, fraction=0.85)
    bed = workspace_grid(robot, 9, z_levels=[zb], fraction=0.85)

    def err3(ik):
        return np.linalg.norm(true.forward(ik(grid)) - grid, axis=1)

    def errz(ik):
        return np.abs(true.forward(ik(bed))[:, 2] - zb)

    nominal_ik = lambda p: kin.inverse(robot, p)  # noqa: E731
    out["nominal_grid_rms"] = rms(err3(nominal_ik))
    out["nominal_bed_z_rms"] = rms(errz(nominal_ik))

    # full 3-D mode
    _, qf, _ = plan(robot, "full", n_full, noise=noise)
    m = check_full(robot, qf, simulate_full(true, qf, noise, rng))
    res = fit(robot, "full", m.q, m.p, names=NAMES, noise=noise)
    xt, xf = true_err.to_vector(), res.errors.to_vector()
    z = {n: (xf[NAMES.index(n)] - xt[NAMES.index(n)]) / res.std_errors[n] for n in res.ident.free}
    out["full"] = res
    out["full_z_scores"] = z
    out["full_grid_rms"] = rms(err3(res.geometry.inverse))
    out["full_bed_z_rms"] = rms(errz(res.geometry.inverse))
    k0 = KlipperDelta.nominal(robot, zb)
    kf, _ = fit_klipper(k0, FIRMWARE6, m.q, m.p, "xyz")
    out["firmware_full_grid_rms"] = rms(err3(kf.inverse))
    out["firmware_full_bed_z_rms"] = rms(errz(kf.inverse))
    # the Klipper fragment lindelta writes from the full fit: the true robot
    # driven by it, the tower circle's offset (which Klipper cannot express,
    # reported) taken off
    ex = klipper_export(robot, m, res, zb)
    off = np.array([ex["offset"][0], ex["offset"][1], 0.0])
    out["export_full_offset"] = off[:2]
    out["export_full_shape_rms"] = rms(np.linalg.norm(
        true.forward(ex["config"].inverse(grid)) - grid - off, axis=1))
    out["export_full_bed_z_rms"] = rms(errz(ex["config"].inverse))

    # probe mode
    pp, _, _ = plan(robot, "probe", n_probe, noise=noise, z_bed=zb)
    zt = simulate_probe(true, pp[:, :2], zb, noise, rng)
    mp = check_probe(robot, np.column_stack([pp[:, :2], zt]), zb)
    resp = fit(robot, "probe", mp.q, z_bed=zb, names=NAMES, noise=noise)
    out["probe"] = resp
    out["probe_grid_rms"] = rms(err3(resp.geometry.inverse))
    out["probe_bed_z_rms"] = rms(errz(resp.geometry.inverse))
    kp, _ = fit_klipper(k0, FIRMWARE6, mp.q, np.column_stack([mp.p[:, :2], np.full(mp.n, zb)]),
                        "z")
    out["firmware_probe_grid_rms"] = rms(err3(kp.inverse))
    out["firmware_probe_bed_z_rms"] = rms(errz(kp.inverse))
    # the Klipper fragment lindelta writes from the probe fit, on the true robot
    out["export_probe_bed_z_rms"] = rms(errz(klipper_export(robot, mp, resp, zb)["config"]
                                             .inverse))
    return out
