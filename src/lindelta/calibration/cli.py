"""``lindelta calibrate``: plan measurement poses, or fit measurements.

    lindelta calibrate --plan CONFIG.toml --out DIR [--poses N] [--mode full|probe|both]
    lindelta calibrate MEASUREMENTS.csv --config CONFIG.toml --out DIR
                       [--mode full|probe] [--params all|firmware|GROUP,...] [--force]

CONFIG is a robot file (its ``[robot]`` table, :func:`lindelta.config.load_robot`).
"""

from __future__ import annotations

import argparse
import math

import numpy as np

from ..errors import ConfigError, ParameterError


def add_parser(sub) -> argparse.ArgumentParser:
    """Add the ``calibrate`` sub-command to an argparse sub-parsers object."""
    p = sub.add_parser(
        "calibrate", help="geometric calibration: plan measurement poses (--plan) or fit "
                          "measurements (tower angles, radii, offsets, rail tilts, rod lengths)")
    p.add_argument("measurements", nargs="?", metavar="MEASUREMENTS.csv",
                   help="measurement CSV (full: q1_m,q2_m,q3_m,x_m,y_m,z_m; probe: x_m,y_m,z_m)")
    p.add_argument("--plan", metavar="CONFIG.toml",
                   help="propose measurement poses for the robot of this file")
    p.add_argument("--config", metavar="CONFIG.toml",
                   help="the nominal robot (a [robot] table) the measurements were taken on")
    p.add_argument("--out", required=True, metavar="DIR", help="output directory")
    p.add_argument("--mode", choices=("full", "probe", "both"), default=None,
                   help="full 3-D positions or probe heights (fit default: from the CSV "
                        "columns; plan default: both)")
    p.add_argument("--params", default="all",
                   help="parameters to fit: all, firmware (dq0, da, dtheta), tilt, groups "
                        "(dtheta, da, dq0, tilt_r, tilt_t, dL) or names such as dL_2, comma "
                        "separated (default all)")
    p.add_argument("--poses", type=int, default=None,
                   help="number of poses to plan (default 40 full, 30 probe)")
    p.add_argument("--noise", type=float, default=1e-5,
                   help="measurement noise, m, for the identifiability test (default 1e-5)")
    p.add_argument("--bed-z", type=float, default=None, dest="bed_z",
                   help="z of the bed plane in the robot frame, m (probe mode, and Klipper's "
                        "z = 0; default the robot's z_max)")
    p.add_argument("--q-home", type=float, default=0.0, dest="q_home",
                   help="commanded slider position at the endstops, m (Klipper "
                        "position_endstop; default 0)")
    p.add_argument("--force", action="store_true",
                   help="overwrite lindelta's own results in DIR (never other files)")
    p.set_defaults(func=run)
    return p


def _robot(path):
    from ..config import load_robot

    return load_robot(path)


def _check_common(args, robot):
    if not (math.isfinite(args.noise) and 0 < args.noise < 1e-2):
        raise ParameterError(f"--noise {args.noise!r}: must be a positive noise level in m, "
                             f"below 0.01 m", keys=("noise",))
    zb = robot.z_max if args.bed_z is None else float(args.bed_z)
    if not (math.isfinite(zb) and robot.z_min <= zb <= robot.z_max):
        raise ParameterError(f"--bed-z {args.bed_z!r}: the bed must lie in the workspace, z in "
                             f"[{robot.z_min}, {robot.z_max}] m", keys=("bed_z",))
    return zb


def run(args) -> int:
    if args.plan and args.measurements:
        raise ConfigError("calibrate: give either --plan CONFIG or MEASUREMENTS.csv --config "
                          "CONFIG, not both")
    if args.plan:
        return _run_plan(args)
    if not args.measurements:
        raise ConfigError("calibrate: give MEASUREMENTS.csv --config CONFIG (fit) or --plan "
                          "CONFIG (propose poses)")
    if not args.config:
        raise ConfigError("calibrate: a fit needs --config CONFIG.toml (the nominal robot the "
                          "measurements were taken on)")
    return _run_fit(args)


# --------------------------------------------------------------------------- #
def _run_plan(args) -> int:
    from ..io import OutputDir, atomic_write_json, atomic_write_text
    from .data import write_csv
    from .estimate import expand_groups
    from .plan import plan

    robot = _robot(args.plan)
    zb = _check_common(args, robot)
    names = expand_groups(args.params)
    modes = ("full", "probe") if args.mode in (None, "both") else (args.mode,)
    out = OutputDir(args.out, force=args.force)
    out.start()
    summary = {"config": str(args.plan), "bed_z_m": zb, "modes": {}}
    md = ["# lindelta calibration plan", "",
          f"Robot: {args.plan}; assumed noise {args.noise * 1e6:g} um; parameters scaled by "
          f"1 mm and 0.5 deg.", ""]
    for mode in modes:
        n = args.poses or (40 if mode == "full" else 30)
        if n < 1:
            raise ParameterError(f"--poses {n}: must be >= 1", keys=("poses",))
        poses, q, ident = plan(robot, mode, n, names, args.noise, zb)
        if mode == "full":
            write_csv(out.file("plan_full.csv"), ("q1_m", "q2_m", "q3_m", "x_m", "y_m", "z_m"),
                      np.column_stack([q, poses]),
                      "full-mode plan: command q1..q3, then replace x_m,y_m,z_m by the "
                      "MEASURED platform position (m, base frame)")
        else:
            write_csv(out.file("plan_probe.csv"), ("x_m", "y_m", "z_m"), poses,
                      f"probe-mode plan: probe at x_m,y_m and replace z_m by the commanded z "
                      f"(m) at which the probe triggered (bed z = {zb:.6g} m)")
        summary["modes"][mode] = {"poses": n, **ident.to_dict()}
        md += [f"## {mode} mode: {n} poses", "",
               f"- identifiable: {ident.rank} of {len(names)}; condition number "
               f"{ident.condition:.3g}" + (f" (all asked: {ident.condition_all:.3g})"
                                           if ident.held else ""),
               f"- held at nominal: {', '.join(ident.held) or 'none'}"]
        for lab in ident.recognised or []:
            md.append(f"- unidentifiable (recognised): {lab}")
        for k in range(len(ident.null_directions)):
            md.append(f"- unidentifiable direction {k + 1}: {ident.describe_null(k)}")
        md.append("")
    atomic_write_json(out.file("plan.json"), summary)
    atomic_write_text(out.file("plan.md"), "\n".join(md) + "\n")
    out.finish()
    print("\n".join(md))
    return 0


def _run_fit(args) -> int:
    from ..io import OutputDir, atomic_write_json, atomic_write_text
    from .data import read_measurements, write_csv
    from .firmware import FIRMWARE6, KlipperDelta, best_klipper, check_q_home, fit_klipper, \
        printer_cfg
    from .estimate import expand_groups, fit
    from .plan import workspace_grid
    from .report import (report_dict, report_markdown, residual_map, write_geometry_toml,
                         write_robot_toml)

    robot = _robot(args.config)
    zb = _check_common(args, robot)
    q_home = check_q_home(robot, args.q_home)
    if args.mode == "both":
        raise ParameterError("--mode both is for --plan; a fit takes full or probe",
                             keys=("mode",))
    meas = read_measurements(args.measurements, robot, args.mode, zb)
    names = expand_groups(args.params)
    res = fit(robot, meas.mode, meas.q, meas.p if meas.mode == "full" else None, zb, names,
              args.noise)
    out = OutputDir(args.out, force=args.force)
    out.start()

    # the firmware's 6-parameter model on the same data
    k0 = KlipperDelta.nominal(robot, zb, q_home)
    if meas.mode == "full":
        kfw, rfw = fit_klipper(k0, FIRMWARE6, meas.q, meas.p, "xyz")
    else:
        kfw, rfw = fit_klipper(k0, FIRMWARE6, meas.q, np.column_stack(
            [meas.p[:, :2], np.full(meas.n, zb)]), "z")
    fw_rms = float(math.sqrt(np.mean(rfw.fun ** 2)))
    # the best Klipper configuration of the fitted robot, and what it leaves
    grid = workspace_grid(robot, 9, 5)
    kbest, kerr = best_klipper(res.geometry, grid, zb, q_home)
    not_expr = [n for n in res.ident.free if n.startswith("tilt")]
    comments = [
        f"fitted from {meas.n} {meas.mode}-mode measurements ({args.measurements})",
        f"not expressible in Klipper: rail tilts ({', '.join(not_expr) or 'none fitted'}) and "
        f"an XY offset of the tower circle; this configuration reproduces the fitted model to "
        f"{math.sqrt(np.mean(kerr ** 2)) * 1e6:.1f} um RMS, {kerr.max() * 1e6:.1f} um max over "
        f"the workspace grid"]
    atomic_write_text(out.file("klipper_printer.cfg"), printer_cfg(kbest, comments))
    write_robot_toml(out.file("robot_calibrated.toml"), res.geometry)
    write_geometry_toml(out.file("geometry.toml"), res.geometry)
    rows = meas.n
    rb = res.residual_before.reshape(rows, -1)
    ra = res.residual_after.reshape(rows, -1)
    cols = (["x_m", "y_m", "z_m"] + [f"r{c}_before_m" for c in "xyz"[:rb.shape[1]]]
            + [f"r{c}_after_m" for c in "xyz"[:ra.shape[1]]])
    if meas.mode == "probe":
        cols = ["x_m", "y_m", "z_m", "rz_before_m", "rz_after_m"]
    write_csv(out.file("residuals.csv"), cols, np.column_stack([meas.p, rb, ra]))
    residual_map(out.file("residual_map.png"), meas, res)
    extra = {"measurements": str(args.measurements), "config": str(args.config),
             "bed_z_m": zb, "q_home_m": q_home,
             "firmware_6_parameter_fit": {
                 "parameters": list(FIRMWARE6), "residual_rms_after_m": fw_rms,
                 "delta_radius_m": kfw.delta_radius,
                 "angles_deg": [math.degrees(a) % 360 for a in kfw.angles],
                 "position_endstop_m": list(kfw.endstops)},
             "klipper_best": {"position_error_rms_m": float(math.sqrt(np.mean(kerr ** 2))),
                              "position_error_max_m": float(kerr.max()),
                              "not_expressible": not_expr + ["xy offset of the tower circle"]}}
    atomic_write_json(out.file("calibration.json"), report_dict(res, extra))
    lines = ["## Firmware 6-parameter model on the same data", "",
             f"Residual RMS after its fit: {fw_rms * 1e6:.2f} um (full model: "
             f"{res.rms_after * 1e6:.2f} um).", "",
             "## Klipper", "", "`klipper_printer.cfg`: " + comments[1] + "."]
    if res.at_bound:
        lines += ["", f"WARNING: {', '.join(res.at_bound)} ended at the bound (+-5 mm / "
                      f"2.5 deg): the data or the nominal robot are not what the model assumes."]
    md = report_markdown(res, lines)
    atomic_write_text(out.file("calibration.md"), md)
    out.finish()
    print(md)
    return 0
