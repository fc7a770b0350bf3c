"""The ``excite`` and ``identify`` sub-commands (wired into ``lindelta.cli``).

    lindelta excite CONFIG.toml --out DIR [--period S] [--periods N] [--harmonics K]
                    [--v-max M_S] [--f-max N] [--seed N] [--force]
    lindelta identify LOG.csv --out DIR --robot ROBOT.toml [--model exact|lumped]
                    [--cutoff HZ] [--v-min M_S] [--holdout F] [--cond-max C] [--force]
"""

from __future__ import annotations

import argparse
import math

from ..commands._args import positive_int


def _positive(text: str) -> float:
    try:
        v = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"must be a number, got {text!r}") from None
    if not (math.isfinite(v) and v > 0):
        raise argparse.ArgumentTypeError(f"must be a finite number > 0, got {text!r}")
    return v


#: excite's limits when neither the command line nor the file gives one
DEFAULT_V_MAX, DEFAULT_F_MAX = 0.5, 50.0


def actuator_limits(path, v_max=None, f_max=None):
    """(v_max m/s, f_max N, where each came from) for ``excite``: the file's
    ``[actuators]`` speed_limit and force_limit (one value or one per rail:
    the smallest) unless a smaller one is given; a larger one is refused,
    since the file says the actuators cannot do it.

    The file is read as ``workspace`` and ``cycle`` read it
    (:func:`lindelta.cycle.read_robot_file`: unknown tables and keys are
    refused), each limit is checked by the schema's
    :func:`~lindelta.schema.scalar_or_vec3`, and a limit beyond
    :data:`lindelta.cycle.MAX_SPEED` or :data:`~lindelta.cycle.MAX_FORCE` is
    refused as ``cycle`` refuses it (a speed in mm/s, a force no carriage
    is driven with)."""
    from ..cycle import MAX_FORCE, MAX_SPEED, read_robot_file
    from ..errors import ConfigError
    from ..schema import Invalid, scalar_or_vec3

    _, data, src = read_robot_file(path)
    act = data.get("actuators") or {}
    check = scalar_or_vec3(positive=True)
    beyond = {"speed_limit": (MAX_SPEED, "and looks like mm/s; lindelta reads m/s (a fast belt "
                                         "drive: 3 m/s)"),
              "force_limit": (MAX_FORCE, "more than any linear delta's carriage is driven with; "
                                         "give the actuators' peak force in N (a NEMA 17 on a "
                                         "GT2 belt: about 40 N)")}
    out = []
    for key, opt, given, dflt, unit in (("speed_limit", "--v-max", v_max, DEFAULT_V_MAX, "m/s"),
                                        ("force_limit", "--f-max", f_max, DEFAULT_F_MAX, "N")):
        raw = act.get(key)
        file_v = None
        if raw is not None:
            try:
                vals = check(raw)
            except Invalid as exc:
                raise ConfigError(f"{src}: [actuators] {key}: {exc} ({unit})", source=src,
                                  table="actuators", key=key) from None
            vals = vals if isinstance(vals, list) else [vals]
            cap, why = beyond[key]
            if max(vals) > cap:
                raise ConfigError(f"{src}: [actuators] {key}: {max(vals):g} {unit} is beyond "
                                  f"{cap:g} {unit} {why}", source=src, table="actuators", key=key)
            file_v = float(min(vals))
        if given is not None and file_v is not None and given > file_v:
            raise ConfigError(f"{opt} {given:g} {unit} is above the {key} of {path} "
                              f"({file_v:g} {unit}, [actuators]): the excitation must respect "
                              f"the actuators' limit; give at most {file_v:g} or leave {opt} out",
                              source=str(path), table="actuators", key=key)
        if given is not None:
            out.append((float(given), f"{opt}"))
        elif file_v is not None:
            out.append((file_v, f"[actuators] {key}"))
        else:
            out.append((dflt, "default"))
    (v, vs), (f, fs) = out
    return v, f, {"v_max": vs, "f_max": fs}


def add_parser(subparsers) -> None:
    """Add ``excite`` and ``identify`` to lindelta's sub-command parser."""
    p = subparsers.add_parser(
        "excite", help="design an exciting trajectory for identification (Fourier series "
                       "optimised for the regressor's condition number)")
    p.add_argument("config", metavar="CONFIG.toml",
                   help="robot or experiment file; its [robot] table gives geometry, gravity and "
                        "nominal masses")
    p.add_argument("--out", required=True, metavar="DIR")
    p.add_argument("--period", type=_positive, default=5.0, help="base period, s (default 5)")
    p.add_argument("--periods", type=positive_int, default=4,
                   help="periods in the CSV to play (default 4)")
    p.add_argument("--harmonics", type=positive_int, default=5, help="harmonics per axis (default 5)")
    p.add_argument("--v-max", type=_positive, default=None,
                   help="slider speed limit, m/s (default: the file's [actuators] speed_limit, "
                        f"else {DEFAULT_V_MAX:g}; never above the file's)")
    p.add_argument("--f-max", type=_positive, default=None,
                   help="actuator force limit of the nominal model, N (default: the file's "
                        f"[actuators] force_limit, else {DEFAULT_F_MAX:g}; never above the file's)")
    p.add_argument("--rate", type=_positive, default=1000.0, help="CSV sample rate, Hz")
    p.add_argument("--starts", type=positive_int, default=3, help="optimiser starting points")
    p.add_argument("--seed", type=int, default=0, help="seed of the starting points")
    p.add_argument("--iterations", type=positive_int, default=150,
                   help="optimiser iterations per start (default 150)")
    p.add_argument("--force", action="store_true",
                   help="overwrite lindelta's own results in DIR (never other files)")
    p.set_defaults(func=run_excite)

    p = subparsers.add_parser(
        "identify", help="identify masses and rail friction from a log (t, q1..q3, f1..f3)")
    p.add_argument("log", metavar="LOG.csv")
    p.add_argument("--out", required=True, metavar="DIR")
    p.add_argument("--robot", metavar="ROBOT.toml", default=None,
                   help="required: the logged robot's file (geometry and gravity; its masses "
                        "are reported as nominal and bound the plausible result)")
    p.add_argument("--model", choices=("exact", "lumped"), default="exact")
    from .defaults import DEFAULT_COND_MAX, DEFAULT_CUTOFF, DEFAULT_V_MIN

    p.add_argument("--cutoff", type=_positive, default=DEFAULT_CUTOFF,
                   help=f"low-pass cut-off for the positions, Hz (default {DEFAULT_CUTOFF:g})")
    p.add_argument("--v-min", type=float, default=DEFAULT_V_MIN,
                   help=f"rail equations slower than this are not fitted, m/s (default "
                        f"{DEFAULT_V_MIN:g})")
    p.add_argument("--holdout", type=float, default=0.2,
                   help="share of the log (its end) held out for validation (default 0.2)")
    p.add_argument("--cond-max", type=_positive, default=DEFAULT_COND_MAX,
                   help=f"refuse a log whose regressor condition number exceeds this "
                        f"(default {DEFAULT_COND_MAX:g})")
    p.add_argument("--force", action="store_true",
                   help="overwrite lindelta's own results in DIR (never other files)")
    p.set_defaults(func=run_identify)




def run(args) -> int:
    """Run the parsed ``excite`` or ``identify`` command; returns the exit status."""
    return args.func(args)


def run_excite(args) -> int:
    from ..trajectories import Helix
    from ..config import load_robot
    from .._util import provenance
    from ..io import OutputDir, atomic_write_json, atomic_write_text
    from . import excitation as E

    robot = load_robot(args.config)
    v_max, f_max, limit_source = actuator_limits(args.config, args.v_max, args.f_max)
    limits = E.Limits(v_max=v_max, f_max=f_max)
    out = OutputDir(args.out, force=args.force)
    names = {k: out.file(k) for k in ("excitation.csv", "excitation.json", "excitation.png",
                                      "experiment.toml")}
    out.start()
    d = E.design(robot, limits, harmonics=args.harmonics, period=args.period,
                 starts=args.starts, seed=args.seed, maxiter=args.iterations)
    duration = args.periods * args.period
    E.write_trajectory_csv(names["excitation.csv"], robot, d.trajectory, duration, args.rate)
    from ..errors import WorkspaceError
    from ..trajectories import check_trajectory

    helix = Helix.paper()
    try:
        check_trajectory(robot, helix, 10.0)
        hc = E.excitation_condition(robot, helix, 10.0, n=2000)
    except WorkspaceError:  # the paper's helix does not fit another robot's workspace
        hc = float("nan")
    doc = {
        "trajectory": d.trajectory.to_dict(),
        "start_m": d.trajectory.start.tolist(),
        "duration_s": duration, "rate_hz": args.rate,
        "condition_number": d.cond,
        "condition_number_initial_guess": d.cond_initial,
        "condition_number_paper_helix": hc,
        "condition_number_definition": "2-norm condition number of the column-normalised "
                                       "stacked regressor of the exact model (masses and "
                                       "friction) over one period",
        "max_slider_speed_m_s": d.max_speed, "max_force_n": d.max_force,
        "xy_max_m": d.xy_max, "z_range_m": list(d.z_range), "shrink": d.shrink,
        "limits": {"v_max_m_s": v_max, "f_max_n": f_max, "from": limit_source,
                   "cond_max_J": limits.cond_max, "xy_fraction": limits.xy_fraction,
                   "z_margin_m": limits.z_margin},
        "optimizer": d.optimizer, "robot": robot.to_dict(), "config": str(args.config),
        "provenance": provenance(),
    }
    atomic_write_json(names["excitation.json"], doc)
    _plot_excitation(robot, d, duration, names["excitation.png"])
    atomic_write_text(names["experiment.toml"], _experiment_toml(robot, d, duration, args))
    out.finish()
    hs = f"{hc:.4g}" if math.isfinite(hc) else "outside this robot's workspace"
    print(f"excitation: condition number {d.cond:.4g} (paper's helix: {hs}); period "
          f"{args.period:g} s x {args.periods}; max slider speed {d.max_speed:.3g} m/s (limit "
          f"{v_max:g}, {limit_source['v_max']}), max force {d.max_force:.3g} N (limit {f_max:g}, "
          f"{limit_source['f_max']}); written to {args.out}")
    return 0


def _experiment_toml(robot, d, duration, args) -> str:
    """An experiment that plays the excitation under the paper's CTC (for
    ``lindelta simulate``; its timeseries.csv is then a log for ``identify``)."""
    import json

    tr = d.trajectory.config()
    lines = [f"# The excitation designed by 'lindelta excite {args.config}' (condition number "
             f"{d.cond:.4g}), played under CTC:",
             "#   lindelta simulate experiment.toml --out run/ && lindelta identify "
             "run/timeseries.csv --out id/ --robot experiment.toml",
             'description = "identification run: exciting trajectory under CTC"', "", "[robot]"]
    lines += [f"{k} = {json.dumps(v)}" for k, v in robot.to_dict().items()]
    lines += ["", "[trajectory]", 'type = "fourier"',
              f"center = {json.dumps(tr['center'])}", f"a = {json.dumps(tr['a'])}",
              f"b = {json.dumps(tr['b'])}", f"period = {json.dumps(tr['period'])}", "",
              "[controller]", 'type = "ctc"', 'model = "rigid-rod"', "kp = 1500.0", "kv = 200.0",
              "", "[plant]", 'type = "mujoco"', "", "[simulation]",
              f"duration = {json.dumps(float(duration))}", "control_rate = 1000.0",
              f"start = {json.dumps([float(x) for x in d.trajectory.start])}  # at rest, p(0)",
              ""]
    return "\n".join(lines)


def _plot_excitation(robot, d, duration, path):
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    import numpy as np

    from ..io import atomic_savefig
    from . import excitation as E

    names, data = E.trajectory_table(robot, d.trajectory, d.trajectory.period, 200.0)
    t = data[:, 0]
    fig, axes = plt.subplots(2, 2, figsize=(10, 6.5))
    ax = axes[0, 0]
    for j, lab in enumerate("xyz"):
        ax.plot(t, data[:, 1 + j] * 1e3 - (0 if lab != "z" else 1e3 * d.trajectory.center[2]),
                label=lab if lab != "z" else "z - z_c")
    ax.set(xlabel="t (s)", ylabel="platform position (mm)",
           title=f"one period ({d.trajectory.period:g} s)")
    ax.legend(fontsize=8)
    ax = axes[0, 1]
    ax.plot(data[:, 1] * 1e3, data[:, 2] * 1e3)
    ax.plot(data[0, 1] * 1e3, data[0, 2] * 1e3, "ko", label="start (at rest)")
    ang = np.linspace(0, 2 * np.pi, 200)
    r = d.xy_max * 1e3
    ax.plot(r * np.cos(ang), r * np.sin(ang), "k:", lw=0.8, label=f"r = {r:.0f} mm")
    ax.set(xlabel="x (mm)", ylabel="y (mm)", title="platform path, top view", aspect="equal")
    ax.legend(fontsize=8)
    ax = axes[1, 0]
    for i in range(3):
        ax.plot(t, data[:, 13 + i], label=f"qd{i + 1}")
    ax.set(xlabel="t (s)", ylabel="slider speed (m/s)", title="slider speeds")
    ax.legend(fontsize=8)
    ax = axes[1, 1]
    for i in range(3):
        ax.plot(t, data[:, 16 + i], label=f"qdd{i + 1}")
    ax.set(xlabel="t (s)", ylabel="slider acceleration (m/s^2)", title="slider accelerations")
    ax.legend(fontsize=8)
    for a in axes.ravel():
        a.grid(alpha=0.3)
    fig.suptitle(f"Excitation: {d.trajectory.harmonics} harmonics per axis, condition number "
                 f"{d.cond:.3g}")
    fig.tight_layout()
    atomic_savefig(fig, path, dpi=110)
    plt.close(fig)


def run_identify(args) -> int:
    from ..config import load_robot
    from ..errors import ConfigError
    from .._util import provenance
    from ..io import OutputDir, atomic_write_json, atomic_write_text
    from . import estimation as S

    if not args.robot:
        raise ConfigError("identify needs the logged robot: pass --robot FILE (a robot or "
                          "experiment file whose [robot] table has its geometry and gravity); "
                          "the fit depends on the geometry, and lindelta does not assume the "
                          "paper's robot (a log of another robot fitted with it gives wrong "
                          "masses with a small force error)", key="robot")
    robot = load_robot(args.robot)
    log = S.read_log(args.log)
    ident = S.identify(log, robot, model=args.model, cutoff=args.cutoff, v_min=args.v_min,
                       holdout=args.holdout, cond_max=args.cond_max)
    out = OutputDir(args.out, force=args.force)  # after the fit: a refused log writes nothing
    files = {k: out.file(k) for k in ("identified_robot.toml", "report.md", "report.json",
                                      "forces.png")}
    out.start()
    atomic_write_text(files["identified_robot.toml"], S.robot_toml(ident))
    atomic_write_text(files["report.md"], S.report_markdown(ident))
    doc = ident.summary()
    doc["robot_file"] = args.robot
    doc["identified_robot"] = ident.robot.to_dict()
    doc["provenance"] = provenance()
    atomic_write_json(files["report.json"], doc)
    S.plot_forces(ident, files["forces.png"])
    out.finish()
    masses = ", ".join(f"{n} = {v:.5g} +- {s:.2g} {u}" for n, v, s, u in
                       zip(ident.names, ident.theta, ident.se, ident.units))
    away = ident.rmse_away_relative
    away = (f"{100 * away:.3g} % away from slider reversals" if math.isfinite(away) else
            "no held-out samples away from reversals")
    print(f"{args.log}: {ident.model} model, condition number {ident.cond:.4g}; {masses}; "
          f"held-out force RMSE {100 * ident.rmse_relative:.3g} % of peak ({away}); written to "
          f"{args.out}")
    return 0
