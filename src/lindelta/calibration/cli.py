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
                   help="number of poses to plan, at least 1 and at most the reachable "
                        "candidates (default 40 full, 30 probe)")
    p.add_argument("--noise", type=float, default=1e-5,
                   help="measurement noise, m, for the identifiability test (default 1e-5)")
    p.add_argument("--bed-z", type=float, default=None, dest="bed_z",
                   help="z of the bed plane in the robot frame, m (probe mode, and Klipper's "
                        "z = 0; default the robot's z_max)")
    p.add_argument("--q-home", type=float, default=0.0, dest="q_home",
                   help="commanded slider position at the endstops, m (Klipper "
                        "position_endstop; default 0)")
    p.add_argument("--frame", choices=("lindelta", "klipper"), default=None,
                   help="frame of the measurements' x_m, y_m, z_m: lindelta's base frame or "
                        "Klipper's (x_K = -x, y_K = y, z_K = z_bed - z); default: what the "
                        "file declares ('# frame: klipper'), else lindelta")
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
#: default number of planned poses per mode
DEFAULT_POSES = {"full": 40, "probe": 30}


def _run_plan(args) -> int:
    from ..io import OutputDir, atomic_write_text
    from .data import write_csv
    from .estimate import expand_groups
    from .plan import candidates, plan
    from .report import write_json

    robot = _robot(args.plan)
    zb = _check_common(args, robot)
    names = expand_groups(args.params)
    modes = ("full", "probe") if args.mode in (None, "both") else (args.mode,)
    # every input is checked, and the plans made, before --out is claimed
    plans = []
    for mode in modes:
        n = DEFAULT_POSES[mode] if args.poses is None else args.poses
        if n < 1:
            raise ParameterError(f"--poses {n}: must be at least 1 (default "
                                 f"{DEFAULT_POSES[mode]} in {mode} mode)", keys=("poses",))
        cand = candidates(robot, mode, zb)
        if n > cand.shape[0]:
            raise ParameterError(
                f"--poses {n}: the {mode}-mode plan chooses among {cand.shape[0]} reachable "
                f"candidate poses (docs/calibration.md, section 4), so at most {cand.shape[0]}",
                keys=("poses",))
        plans.append((mode, n, *plan(robot, mode, n, names, args.noise, zb)))
    out = OutputDir(args.out, force=args.force)
    out.start()
    summary = {"config": str(args.plan), "bed_z_m": zb, "frame": "lindelta", "modes": {}}
    md = ["# lindelta calibration plan", "",
          f"Robot: {args.plan}; assumed noise {args.noise * 1e6:g} um; parameters scaled by "
          f"1 mm and 0.5 deg. Every pose passes lindelta's workspace check (cond(J) <= 10, "
          f"rail strokes, joint ranges) with 2 mm to spare.", ""]
    for mode, n, poses, q, ident in plans:
        if mode == "full":
            write_csv(out.file("plan_full.csv"), ("q1_m", "q2_m", "q3_m", "x_m", "y_m", "z_m"),
                      np.column_stack([q, poses]),
                      "full-mode plan: command q1..q3, then replace x_m,y_m,z_m by the "
                      "MEASURED platform position (m, base frame)\nframe: lindelta")
        else:
            write_csv(out.file("plan_probe.csv"), ("x_m", "y_m", "z_m"), poses,
                      f"probe-mode plan: probe at x_m,y_m and replace z_m by the commanded z "
                      f"(m) at which the probe triggered (bed z = {zb:.6g} m)\nframe: lindelta")
        summary["modes"][mode] = {"poses": n, **ident.to_dict()}
        md += [f"## {mode} mode: {n} poses", "",
               f"- identifiable: {ident.rank} of {len(names)}; condition number "
               + _cond(ident.condition) + (f" (all asked: {_cond(ident.condition_all)})"
                                           if ident.held else ""),
               f"- held at nominal: {', '.join(ident.held) or 'none'}"]
        for lab in ident.recognised or []:
            md.append(f"- unidentifiable (recognised): {lab}")
        for k in range(len(ident.null_directions)):
            md.append(f"- unidentifiable direction {k + 1}: {ident.describe_null(k)}")
        md.append("")
    write_json(out.file("plan.json"), summary)
    atomic_write_text(out.file("plan.md"), "\n".join(md) + "\n")
    out.finish()
    print("\n".join(md))
    return 0


def _cond(c) -> str:
    return "infinite (a direction is exactly invisible)" if c is None else f"{c:.3g}"


def _run_fit(args) -> int:
    import sys

    from ..io import OutputDir, atomic_write_text
    from .data import read_measurements, write_csv
    from .estimate import expand_groups, fit
    from .firmware import check_q_home
    from .report import (report_dict, report_markdown, residual_map, write_geometry_toml,
                         write_json, write_robot_toml)

    robot = _robot(args.config)
    zb = _check_common(args, robot)
    q_home = check_q_home(robot, args.q_home)
    if args.mode == "both":
        raise ParameterError("--mode both is for --plan; a fit takes full or probe",
                             keys=("mode",))
    meas = read_measurements(args.measurements, robot, args.mode, zb, args.frame)
    names = expand_groups(args.params)
    res = fit(robot, meas.mode, meas.q, meas.p if meas.mode == "full" else None, zb, names,
              args.noise)
    export = _klipper_export(robot, meas, res, zb, q_home)
    warnings = list(meas.warnings)
    for w in warnings:
        print(f"lindelta: warning: {w}", file=sys.stderr, flush=True)
    out = OutputDir(args.out, force=args.force)
    out.start()
    comments = [f"fitted from {meas.n} {meas.mode}-mode measurements ({args.measurements}, "
                f"{meas.frame} frame)"] + export["comments"]
    atomic_write_text(out.file("klipper_printer.cfg"), export["cfg"](comments))
    write_robot_toml(out.file("robot_calibrated.toml"), res.geometry)
    write_geometry_toml(out.file("geometry.toml"), res.geometry)
    rows = meas.n
    rb = res.residual_before.reshape(rows, -1)
    ra = res.residual_after.reshape(rows, -1)
    cols = (["x_m", "y_m", "z_m"] + [f"r{c}_before_m" for c in "xyz"[:rb.shape[1]]]
            + [f"r{c}_after_m" for c in "xyz"[:ra.shape[1]]])
    if meas.mode == "probe":
        cols = ["x_m", "y_m", "z_m", "rz_before_m", "rz_after_m"]
    write_csv(out.file("residuals.csv"), cols, np.column_stack([meas.p, rb, ra]),
              "frame: lindelta")
    residual_map(out.file("residual_map.png"), meas, res)
    extra = {"measurements": str(args.measurements), "config": str(args.config),
             "bed_z_m": zb, "q_home_m": q_home,
             "frame": {"input": meas.frame, "declared": meas.frame_declared,
                       "outputs": "lindelta"},
             "firmware_6_parameter_fit": export["fw6"],
             "klipper_export": export["json"], "warnings": warnings}
    write_json(out.file("calibration.json"), report_dict(res, extra))
    lines = ["## Firmware 6-parameter model on the same data", "",
             f"Residual RMS after its fit: {export['fw6']['residual_rms_after_m'] * 1e6:.2f} um "
             f"(full model: {res.rms_after * 1e6:.2f} um).", "",
             "## Klipper", "", "`klipper_printer.cfg`: " + "; ".join(export["comments"]) + "."]
    if res.at_bound:
        lines += ["", f"WARNING: {', '.join(res.at_bound)} ended at the bound (+-5 mm / "
                      f"2.5 deg): the data or the nominal robot are not what the model assumes."]
    lines += [f"\nWARNING: {w}" for w in warnings]
    md = report_markdown(res, lines)
    atomic_write_text(out.file("calibration.md"), md)
    out.finish()
    print(md)
    return 0


def _klipper_names(names) -> str:
    words = []
    if any(n.startswith("endstop") for n in names):
        words.append("the 3 position_endstop")
    if "delta_radius" in names:
        words.append("delta_radius and the angles of stepper_a and stepper_b")
    if "arm_1" in names:
        words.append("the 3 arm_length")
    return ", ".join(words) or "nothing (too few measurements)"


def _klipper_export(robot, meas, res, zb, q_home) -> dict:
    """The Klipper fragment of a fit and what it leaves (docs/calibration.md,
    section 6). Probe mode: the firmware's own 6 parameters fitted to the
    probe heights (what the data determine; Klipper's DELTA_CALIBRATE);
    full mode: the 10 values that best reproduce the fitted robot over the
    workspace grid, with the tower circle's XY offset left free and reported."""
    from .firmware import FIRMWARE6, KlipperDelta, bed_through, best_klipper, fit_klipper, \
        printer_cfg
    from .plan import workspace_grid

    rms = lambda x: float(math.sqrt(np.mean(np.square(x))))  # noqa: E731
    k0 = KlipperDelta.nominal(robot, zb, q_home)
    # Klipper's DELTA_CALIBRATE set, reduced as lindelta's fit was: the
    # endstops stand for dq0, the radius and two angles for the tower triangle
    kinds = {n.rsplit("_", 1)[0] for n in res.ident.free}
    fw_names = tuple(n for n in FIRMWARE6 if (n.startswith("endstop") and "dq0" in kinds)
                     or (not n.startswith("endstop") and kinds & {"da", "dtheta"}))
    if len(fw_names) >= meas.n * (3 if meas.mode == "full" else 1) or not fw_names:
        fw_names = ()
    if meas.mode == "full":
        kfw, rfw = fit_klipper(k0, fw_names, meas.q, meas.p, "xyz") if fw_names else (k0, None)
    else:
        kfw, rfw = fit_klipper(k0, fw_names, meas.q, np.column_stack(
            [meas.p[:, :2], np.full(meas.n, zb)]), "z") if fw_names else (k0, None)
    if rfw is None:
        r_fw = (bed_through(k0, meas.q, zb) if meas.mode == "probe"
                else (k0.forward(meas.q) - meas.p).ravel())
    else:
        r_fw = rfw.fun
    fw6 = {"parameters": list(fw_names), "residual_rms_after_m": rms(r_fw),
           "delta_radius_m": kfw.delta_radius,
           "angles_deg": [math.degrees(a) % 360 for a in kfw.angles],
           "position_endstop_m": list(kfw.endstops)}
    tilts = [n for n in res.ident.free if n.startswith("tilt")]
    if meas.mode == "probe":
        # the export: the firmware's own fit of what lindelta's fit found the
        # probe heights determine; the arm lengths too when it freed dL
        ex_names = fw_names
        if "dL" in kinds and len(fw_names) + 3 < meas.n:
            ex_names = fw_names + ("arm_1", "arm_2", "arm_3")
        kex = fit_klipper(k0, ex_names, meas.q, np.column_stack(
            [meas.p[:, :2], np.full(meas.n, zb)]), "z")[0] if ex_names != fw_names else kfw
        bed = bed_through(kex, meas.q, zb)
        comments = [
            f"probe mode: the values are Klipper's model fitted to the probe heights: "
            f"{_klipper_names(ex_names)}, the rest nominal (stepper_c's angle: a rotation "
            f"about Z is invisible to a bed), what the probe data determine",
            f"bed through these values: {rms(bed) * 1e6:.1f} um RMS, "
            f"{np.abs(bed).max() * 1e6:.1f} um max over the {meas.n} probed points "
            f"(lindelta's {len(res.ident.free)}-parameter model: {res.rms_after * 1e6:.1f} um "
            f"RMS; the difference is what Klipper's model cannot express, e.g. rail tilts); "
            f"XY scale and height-dependent errors are not seen by a probe"]
        js = {"source": "Klipper's model fitted to the probe heights",
              "parameters": list(ex_names),
              "bed_rms_m": rms(bed), "bed_max_m": float(np.abs(bed).max()),
              "model_bed_rms_m": res.rms_after}
        return {"cfg": lambda c: printer_cfg(kex, c), "comments": comments, "fw6": fw6,
                "json": js}
    grid = workspace_grid(robot, 9, 5)
    bed_pts = workspace_grid(robot, 9, z_levels=[zb])
    ex = best_klipper(res.geometry, grid, zb, q_home, bed_pts)
    ox, oy = ex.offset
    comments = [
        f"full mode: the 10 values that best reproduce the fitted robot over the workspace "
        f"grid ({grid.shape[0]} points); they leave a shape error of "
        f"{rms(ex.shape_error) * 1e6:.1f} um RMS ({ex.shape_error.max() * 1e6:.1f} um max) "
        f"and a bed of {rms(ex.bed_z_error) * 1e6:.1f} um RMS (as the fitted model predicts)",
        f"not expressible in Klipper: the XY offset of the tower circle, left free: the print "
        f"lands shifted by x_K {-ox * 1e3:+.3f} mm, y_K {oy * 1e3:+.3f} mm (lindelta x "
        f"{ox * 1e3:+.3f}, y {oy * 1e3:+.3f} mm), undistorted; rail tilts "
        f"({', '.join(tilts) or 'none fitted'})"]
    js = {"source": "10 values fitted to the fitted model over the workspace grid, tower "
                    "circle offset free",
          "shape_error_rms_m": rms(ex.shape_error), "shape_error_max_m": float(ex.shape_error.max()),
          "position_error_rms_m": rms(ex.position_error),
          "bed_rms_m": rms(ex.bed_z_error),
          "tower_circle_offset_m": [ox, oy], "tower_circle_offset_klipper_m": [-ox, oy],
          "not_expressible": tilts + ["xy offset of the tower circle"]}
    return {"cfg": lambda c: printer_cfg(ex.config, c), "comments": comments, "fw6": fw6,
            "json": js}
