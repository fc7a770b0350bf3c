"""``lindelta calibrate``: plan measurement poses, or fit measurements.

    lindelta calibrate --plan CONFIG.toml --out DIR [--poses N] [--mode full|probe|both]
    lindelta calibrate MEASUREMENTS.csv --config CONFIG.toml --out DIR
                       [--mode full|probe] [--params all|firmware|GROUP,...]
                       [--frame lindelta|klipper] [--force]

CONFIG is a robot file (its ``[robot]`` table, :func:`lindelta.config.load_robot`).
"""

from __future__ import annotations

import argparse
import math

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
        if args.frame is not None:
            raise ParameterError("calibrate --plan: --frame is for a fit; the plan is written "
                                 "in lindelta's frame (its files declare '# frame: lindelta')",
                                 keys=("frame",))
        return _run_plan(args)
    if not args.measurements:
        raise ConfigError("calibrate: give MEASUREMENTS.csv --config CONFIG (fit) or --plan "
                          "CONFIG (propose poses)")
    if not args.config:
        raise ConfigError("calibrate: a fit needs --config CONFIG.toml (the nominal robot the "
                          "measurements were taken on)")
    if args.poses is not None:
        raise ParameterError("calibrate: --poses is for --plan; a fit uses every row of "
                             "MEASUREMENTS.csv", keys=("poses",))
    return _run_fit(args)


# --------------------------------------------------------------------------- #
#: a fit whose residual standard deviation exceeds this many times --noise is
#: reported with a warning
SIGMA_WARN = 5.0
#: default number of planned poses per mode
DEFAULT_POSES = {"full": 40, "probe": 30}


def _run_plan(args) -> int:
    import numpy as np

    from ..io import OutputDir, atomic_write_json, atomic_write_text
    from .data import write_csv
    from .estimate import expand_groups
    from .plan import candidates, plan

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
        plans.append((mode, n, *plan(robot, mode, n, names, args.noise, zb, cand=cand)))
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
    atomic_write_json(out.file("plan.json"), summary)
    atomic_write_text(out.file("plan.md"), "\n".join(md) + "\n")
    out.finish()
    print("\n".join(md))
    return 0


def _cond(c) -> str:
    return "infinite (a direction is exactly invisible)" if c is None else f"{c:.3g}"


def _run_fit(args) -> int:
    import sys

    import numpy as np

    from ..io import OutputDir, atomic_write_text
    from .data import read_measurements, write_csv
    from .estimate import expand_groups, fit
    from .firmware import check_q_home, klipper_export
    from ..io import atomic_write_json
    from .report import (report_dict, report_markdown, residual_map, write_geometry_toml,
                         write_robot_toml)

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
    export = klipper_export(robot, meas, res, zb, q_home)
    warnings = list(meas.warnings)
    if res.sigma > SIGMA_WARN * args.noise:
        warnings.append(
            f"the residual after the fit ({res.sigma * 1e6:.3g} um standard deviation) is "
            f"{res.sigma / args.noise:.3g} times the assumed noise (--noise "
            f"{args.noise * 1e6:g} um): the fitted parameters do not explain the measurements "
            f"(parameters held or not asked, rows of another robot, or a wrong --noise)")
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
    atomic_write_json(out.file("calibration.json"), report_dict(res, extra))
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
