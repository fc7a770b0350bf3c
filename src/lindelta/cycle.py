"""The minimum pick-and-place cycle time of a robot against payload.

One cycle is the vendors' test motion: from the pick point up ``height_up``,
across ``span``, down ``height_down`` to the place point, ``dwell``, and back
the same way, ``dwell`` (default 25/305/25 mm, scaled down with a warning
where the workspace is smaller; :func:`lindelta.motion.fit_pick_place`).
Each move is timed in minimum time under the actuators' force and speed
limits with the exact rigid-rod model (:func:`lindelta.motion.timing.time_optimal`);
the cycle time is the sum, picks per minute 60 / cycle time.

``lindelta cycle CONFIG --out DIR`` writes ``cycle.json``, ``cycle_table.md``
(the table in the shape vendors publish), ``cycle_vs_payload.png``,
``cycle_forces.png`` and ``cycle_timeseries.csv`` (the force traces of the
limiting case: the heaviest payload), and ``cycle_sizing.png`` (force
against speed per axis, with the motor's rated curve when a
``[transmission]`` gives one). ``--verify`` plays the cycle of every
payload on the MuJoCo plant under CTC and holds each to the documented
tolerance (:func:`verify_payloads`); a miss makes ``cycle.json`` say
``"complete": false`` and the command exit with status 1. Work bounds
(:data:`MAX_FORCE`, :data:`MAX_CYCLE_S`) are checked before anything is
timed (:func:`check_work`).
"""

from __future__ import annotations

import math
import time
import warnings
from pathlib import Path

import numpy as np

from . import plugins
from .errors import ConfigError, LindeltaError, ParameterError, WorkspaceError
from ._util import show
from .params import RobotParams
from .schema import REQUIRED, Field, Invalid, Schema, optional, real, scalar_or_vec3, vec3
from .trajectories.motion_kinds import MM_LENGTH_RODS

__all__ = ["CycleSpec", "cycle_time", "cycle_table", "load_cycle_config", "run"]

#: tables a cycle file may hold
_TABLES = {"robot", "actuators", "cycle", "transmission"}
#: carriage speed limits beyond this (m/s) are taken for mm/s
MAX_SPEED = 50.0
#: carriage force limits beyond this (N) are refused: no linear delta's
#: carriage is driven with more than 100 kN (industrial linear motors peak at
#: a few kN), and the timing's arithmetic overflows near 1e308
MAX_FORCE = 1e5
#: a cycle length ([cycle] span, height_up, height_down) beyond this many rod
#: lengths cannot fit any workspace (its reach is at most 2 L across) and is
#: taken for millimetres: the same rule as a pick_place trajectory's lengths
MAX_LENGTH_IN_RODS = MM_LENGTH_RODS
#: the longest cycle ``lindelta cycle`` computes, s: its limiting case is
#: written as a time series at SAMPLE_RATE (and played on MuJoCo at 1 kHz
#: with --verify); a longer one is refused before any work with the estimate
MAX_CYCLE_S = 120.0
#: samples per second of the limiting case's time series
SAMPLE_RATE = 2000.0


class CycleSpec(dict):
    """The [cycle] and [actuators] settings (a dict with defaults)."""


def _payloads(v):
    if not isinstance(v, list) or not 1 <= len(v) <= 100:
        raise Invalid(f"a list of 1 to 100 masses (kg), got {show(v)}")
    out = []
    for k, x in enumerate(v):
        try:
            out.append(_MASS(x))
        except Invalid as exc:
            raise Invalid(f"element {k} {exc}") from None
    return out


def _as_given(kind: str):
    """A value passed on as given, to a class that checks it (the transmission)."""
    def check(v):
        return v
    check.kind = kind
    return check


_MASS = real(nonneg=True)
_payloads.kind = "list of 1 to 100 numbers >= 0"

#: [cycle]: the vendors' test motion and the payloads it is timed for
CYCLE = Schema(
    height_up=Field(real(positive=True), 0.025, "m", "lift at the pick point"),
    span=Field(real(positive=True), 0.305, "m", "pick to place, horizontal"),
    height_down=Field(optional(real(positive=True)), None, "m",
                      "descent at the place point (omitted: height_up)"),
    orientation_deg=Field(real(), 0.0, "deg", "span direction about the up axis"),
    dwell=Field(real(nonneg=True), 0.0, "s", "pause at each end"),
    payloads=Field(_payloads, [0.0, 0.1, 0.5, 1.0], "kg", "payloads the cycle is timed for"),
    center=Field(optional(vec3()), None, "m",
                 "centre of the cycle (omitted: the workspace's centre)"),
    blend_fraction=Field(real(positive=True, hi=1.0), 0.9, "",
                         "corner blend as a fraction of the smaller height"),
).with_options(doc="the pick-and-place test cycle (lindelta cycle)")
#: [actuators]: the carriages' limits (required by lindelta cycle)
ACTUATORS = Schema(
    force_limit=Field(scalar_or_vec3(positive=True), REQUIRED, "N",
                      "peak force of each carriage, one value or 3"),
    speed_limit=Field(scalar_or_vec3(positive=True), REQUIRED, "m/s",
                      "top speed of each carriage, one value or 3"),
).with_options(doc="the carriages' force and speed limits")
#: [transmission]: the drive (lindelta.sizing.Transmission checks its values)
TRANSMISSION = Schema(
    kind=Field(_as_given("'belt' | 'screw'"), "belt", "", "belt (pulley) or lead screw"),
    pulley_radius=Field(_as_given("number > 0 (belt)"), None, "m",
                        "pulley radius: carriage speed v = omega r"),
    lead=Field(_as_given("number > 0 (screw)"), None, "m", "lead per revolution"),
    efficiency=Field(_as_given("number in (0, 1]"), 1.0, "", "efficiency of the drive"),
    rotor_inertia=Field(_as_given("number >= 0"), 0.0, "kg m^2",
                        "motor rotor (plus pulley or screw)"),
    rated_curve=Field(_as_given("list of [rpm, N m] rows"), None, "rpm, N m",
                      "peak torque against speed, linear between the points"),
    rated_torque=Field(_as_given("number > 0"), None, "N m", "continuous (RMS) torque rating"),
).with_options(doc="the motor drive, for the sizing figure")
#: the planning tables a robot file may hold, each checked by every command
PLANNING = {"cycle": CYCLE, "actuators": ACTUATORS, "transmission": TRANSMISSION}


def _resolve(src, table: str, raw, partial: bool = False) -> dict:
    try:
        return PLANNING[table].resolve(raw, owner=table, partial=partial)
    except ParameterError as exc:
        key = exc.keys[0] if exc.keys else None
        where = f"[{table}] {key}" if key else f"[{table}]"
        raise ConfigError(f"{src}: {where}: {exc.reason}", source=src, table=table, key=key,
                          reason=exc.reason) from None


def _check_planning_keys(src, data) -> None:
    """The keys of [actuators], [cycle] and [transmission], whichever command
    reads the file (``workspace`` reads only [robot], but a misspelt limit
    would otherwise pass unnoticed until ``cycle`` runs)."""
    for table in PLANNING:
        if data.get(table) is not None:
            _resolve(src, table, data[table], partial=True)


def read_robot_file(path):
    """(robot, data, source) of a robot file for ``workspace`` and ``cycle``.

    The file holds a [robot] table (omitted keys: Table I) and may hold
    [actuators], [cycle] and [transmission] tables (their keys are checked
    here, for every command); an experiment file (one with a [controller]
    table) may hold them too, and its robot is read by
    :func:`lindelta.config.load_robot` (its [robot] table only: the
    trajectory and the rest of the experiment are not used here). ``data``
    holds the planning tables of either kind of file.
    """
    from ._util import nearest, read_toml
    from .config import robot_from_table

    p = Path(path)
    data = read_toml(p, "config")
    plugins.load_document(data, p)
    src = str(p)
    if isinstance(data, dict) and "controller" in data:
        from .config import load_robot

        robot = load_robot(p)
        planning = {k: v for k, v in data.items() if k in _TABLES - {"robot"}}
        _check_planning_keys(src, planning)
        return robot, planning, src
    for k, v in data.items():
        if k == "description":
            continue
        if k not in _TABLES:
            near = nearest(k, sorted(_TABLES))
            raise ConfigError(f"{src}: unknown table [{k}]" + (f"; did you mean [{near}]?" if near
                              else "") + f"; allowed: {', '.join(f'[{t}]' for t in sorted(_TABLES))}"
                              " (or an experiment file with [controller])",
                              source=src, table=k)
        if not isinstance(v, dict):
            raise ConfigError(f"{src}: [{k}] must be a table", source=src, table=k)
    _check_planning_keys(src, data)
    return robot_from_table(data.get("robot"), src), data, src


def load_cycle_config(path):
    """(robot, spec, transmission) of a cycle file: [robot], [actuators]
    (force_limit N and speed_limit m/s, one value or three, required),
    [cycle] (geometry, dwell, payloads) and an optional [transmission]."""
    from .sizing import Transmission

    robot, data, src = read_robot_file(path)
    if "actuators" not in data:
        raise ConfigError(f"{src}: [actuators]: missing required table (force_limit in N and "
                          f"speed_limit in m/s per carriage; see examples/pick_and_place.toml)",
                          source=src, table="actuators")
    spec = CycleSpec(**_resolve(src, "cycle", data.get("cycle")),
                     **_resolve(src, "actuators", data["actuators"]))
    for k in ("force_limit", "speed_limit"):
        spec[k] = spec[k] if isinstance(spec[k], list) else [spec[k]]
    where = f"{src}: [actuators]"
    if max(spec["force_limit"]) > MAX_FORCE:
        raise ConfigError(f"{where} force_limit: {max(spec['force_limit']):g} N is beyond "
                          f"{MAX_FORCE:g} N, more than any linear delta's carriage is driven "
                          f"with; give the actuators' peak force in N (a NEMA 17 on a GT2 belt: "
                          f"about 40 N)", source=src, table="actuators", key="force_limit")
    if max(spec["speed_limit"]) > MAX_SPEED:
        raise ConfigError(f"{where} speed_limit: {max(spec['speed_limit']):g} m/s is beyond "
                          f"{MAX_SPEED:g} m/s and looks like mm/s; lindelta reads m/s (a fast "
                          f"belt drive: 3 m/s)", source=src, table="actuators", key="speed_limit")
    where = f"{src}: [cycle]"
    if 2.0 * spec["dwell"] > MAX_CYCLE_S:
        raise ConfigError(f"{where} dwell: {spec['dwell']:g} s at each end makes a cycle of "
                          f"more than twice that, {_samples_text(2.0 * spec['dwell'])}; "
                          f"lindelta computes cycles up to {MAX_CYCLE_S:g} s (the dwell is in "
                          f"seconds)", source=src, table="cycle", key="dwell")
    given = data.get("cycle", {})
    for k in ("height_up", "span", "height_down"):
        if k in given and spec[k] > MAX_LENGTH_IN_RODS * robot.L:
            raise ConfigError(f"{where} {k}: {spec[k]:g} m is more than {MAX_LENGTH_IN_RODS:g} "
                              f"rod lengths (L = {robot.L:g} m): it cannot fit the workspace and "
                              f"looks like a length in millimetres; lindelta uses SI units (m: "
                              f"the vendors' cycle is height_up = 0.025, span = 0.305)",
                              source=src, table="cycle", key=k)
    from .params import MAX_MASS

    heavy = [m for m in spec["payloads"] if m > MAX_MASS]
    if heavy:
        raise ConfigError(f"{where} payloads: {heavy[0]:g} kg: more than {MAX_MASS:g} kg looks "
                          f"like a mass given in grams ({heavy[0]:g} g = {heavy[0] / 1000:g} kg); "
                          f"lindelta uses SI units (kg)", source=src, table="cycle", key="payloads")
    tr = None
    if "transmission" in data:
        t = dict(data["transmission"])
        try:
            if "rated_curve" in t and isinstance(t["rated_curve"], list):
                t["rated_curve"] = tuple(tuple(r) if isinstance(r, list) else r
                                         for r in t["rated_curve"])
            tr = Transmission(**t)
        except TypeError as exc:
            raise ConfigError(f"{src}: [transmission]: {exc}", source=src,
                              table="transmission") from None
        except ParameterError as exc:
            raise ConfigError(f"{src}: [transmission] {', '.join(exc.keys)}: {exc}", source=src,
                              table="transmission", key=", ".join(exc.keys) or None) from None
    return robot, spec, tr


def _samples_text(duration_s: float) -> str:
    """The work a cycle of this length asks for, for a message."""
    n = duration_s * SAMPLE_RATE
    if not math.isfinite(n):
        return "more samples of its time series than a float can count"
    return (f"{n:.3g} samples of its time series at {SAMPLE_RATE:g} Hz (about "
            f"{n * 13 * 8 / 2 ** 20:.3g} MiB in memory)")


def check_work(robot: RobotParams, spec) -> dict:
    """Refuse, before any timing, a cycle that would last longer than
    :data:`MAX_CYCLE_S`: its length is at least 2 dwell plus, for each move,
    the longest carriage travel along the path over that carriage's speed
    limit (a lower bound of the time-optimal duration). Returns the estimate
    (``min_cycle_s``; ``travel_m`` per carriage)."""
    from .motion import fit_pick_place
    from .motion.timing import joint_path

    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        path, _ = fit_pick_place(robot, spec["height_up"], spec["span"], spec["height_down"],
                                 spec["orientation_deg"], spec["center"], spec["blend_fraction"])
    q = joint_path(robot, path, np.linspace(0.0, path.length, 2001))[0]
    travel = np.abs(np.diff(q, axis=0)).sum(axis=0)
    v = np.broadcast_to(np.asarray(spec["speed_limit"], dtype=float), (3,))
    t_move = float((travel / v).max())
    low = 2.0 * t_move + 2.0 * spec["dwell"]
    if low > MAX_CYCLE_S:
        k = int(np.argmax(travel / v))
        raise ConfigError(
            f"[actuators] speed_limit: carriage {k + 1} travels {travel[k]:.4g} m each way at "
            f"most {v[k]:g} m/s, so the cycle lasts at least {low:.4g} s, "
            f"{_samples_text(low)}; lindelta computes cycles up to {MAX_CYCLE_S:g} s: raise "
            f"speed_limit (m/s) or shorten the dwell", table="actuators", key="speed_limit")
    return {"min_cycle_s": low, "travel_m": travel.tolist()}


def cycle_time(robot: RobotParams, f_max, v_max, payload: float | None = None,
               height_up=0.025, span=0.305, height_down=None, orientation_deg=0.0,
               dwell=0.0, center=None, blend_fraction=0.9, method="own"):
    """Minimum cycle time of the pick-and-place cycle for one payload.

    Returns
    -------
    dict: cycle_time_s, picks_per_minute, move_times_s (there, back),
    geometry (of :func:`~lindelta.motion.fit_pick_place`), payload_kg,
    limiting (the actuator and limit most used, and its share of the time),
    and ``moves``: the two :class:`~lindelta.motion.timing.TimedPath`.
    """
    from .motion import BlendedPath, fit_pick_place
    from .motion.timing import forces_along, time_optimal

    rob = robot if payload is None else robot.replace(m_load=float(payload))
    path, info = fit_pick_place(rob, height_up, span, height_down, orientation_deg, center,
                                blend_fraction)
    back = BlendedPath(path.points[::-1], path.blend)
    try:
        moves = [time_optimal(rob, pp, f_max, v_max, method=method) for pp in (path, back)]
    except WorkspaceError as exc:
        raise WorkspaceError(f"payload {rob.m_load:g} kg: {exc}") from None
    T = sum(m.duration for m in moves) + 2.0 * dwell
    # which limit is active, share of the moving time
    f_lim = np.broadcast_to(np.asarray(f_max, dtype=float), (3,))
    v_lim = np.broadcast_to(np.asarray(v_max, dtype=float), (3,))
    share = np.zeros(6)
    for m in moves:
        t = np.linspace(0.0, m.duration, 2001)
        _, qd, _, f = forces_along(rob, m, t)
        use = np.concatenate([np.abs(f) / f_lim, np.abs(qd) / v_lim], axis=1)
        share += (use >= 0.99).mean(axis=0) * m.duration
    share /= sum(m.duration for m in moves)
    names = [f"force {i + 1}" for i in range(3)] + [f"speed {i + 1}" for i in range(3)]
    return {"payload_kg": rob.m_load, "cycle_time_s": T, "picks_per_minute": 60.0 / T,
            "move_times_s": [m.duration for m in moves], "dwell_s": float(dwell),
            "geometry": info, "limit_active_share": dict(zip(names, share.round(4).tolist())),
            "grid": [m.meta for m in moves], "moves": moves, "robot": rob}


def cycle_table(robot: RobotParams, f_max, v_max, payloads, **geometry):
    """:func:`cycle_time` for each payload (kg); a list of its dicts."""
    return [cycle_time(robot, f_max, v_max, payload=m, **geometry) for m in payloads]


def _lim(v) -> str:
    """A limit of one value or three for a title."""
    v = list(v) if isinstance(v, (list, tuple)) else [v]
    return f"{v[0]:g}" if len(v) == 1 else "/".join(f"{x:g}" for x in v)


def _table_md(rows, spec, robot) -> str:
    g = rows[0]["geometry"]
    lines = [
        f"Pick-and-place cycle {g['height_up_m'] * 1e3:.1f} / {g['span_m'] * 1e3:.1f} / "
        f"{g['height_down_m'] * 1e3:.1f} mm (up / across / down), dwell {spec['dwell']:.3g} s "
        f"at each end, actuator limits {_lim(spec['force_limit'])} N and "
        f"{_lim(spec['speed_limit'])} m/s, "
        f"time-optimal with the exact rigid-rod model.",
        "",
        "| payload (kg) | cycle time (s) | picks per minute | move there (s) | move back (s) | "
        "limit used most |",
        "|---:|---:|---:|---:|---:|---|",
    ]
    for r in rows:
        top = max(r["limit_active_share"].items(), key=lambda kv: kv[1])
        lines.append(f"| {r['payload_kg']:.3g} | {r['cycle_time_s']:.4f} | "
                     f"{r['picks_per_minute']:.1f} | {r['move_times_s'][0]:.4f} | "
                     f"{r['move_times_s'][1]:.4f} | {top[0]} ({top[1] * 100:.0f} % of the time) |")
    if g.get("warning"):
        lines += ["", f"Note: {g['warning']}."]
    return "\n".join(lines) + "\n"


def _plots(rows, limiting, path_payload, path_forces, t, f, qd, spec):
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from .io import atomic_savefig

    m = [r["payload_kg"] for r in rows]
    fig, ax = plt.subplots(figsize=(7, 4.2), constrained_layout=True)
    ax.plot(m, [r["cycle_time_s"] for r in rows], "o-", color="C0")
    ax.set_xlabel("payload (kg)")
    ax.set_ylabel("minimum cycle time (s)", color="C0")
    ax2 = ax.twinx()
    ax2.plot(m, [r["picks_per_minute"] for r in rows], "s--", color="C1")
    ax2.set_ylabel("picks per minute", color="C1")
    g = rows[0]["geometry"]
    ax.set_title(f"Pick-and-place {g['height_up_m'] * 1e3:.0f}/{g['span_m'] * 1e3:.0f}/"
                 f"{g['height_down_m'] * 1e3:.0f} mm, dwell {spec['dwell']:g} s, limits "
                 f"{_lim(spec['force_limit'])} N, {_lim(spec['speed_limit'])} m/s", fontsize=10)
    ax.grid(alpha=0.3)
    atomic_savefig(fig, path_payload, dpi=110)
    plt.close(fig)
    fmax = np.broadcast_to(np.asarray(spec["force_limit"], dtype=float), (3,))
    vmax = np.broadcast_to(np.asarray(spec["speed_limit"], dtype=float), (3,))
    fig, axs = plt.subplots(2, 1, figsize=(9, 6), sharex=True, constrained_layout=True)
    for i in range(3):
        axs[0].plot(t, f[:, i], color=f"C{i}", label=f"axis {i + 1}")
        axs[1].plot(t, qd[:, i], color=f"C{i}", label=f"axis {i + 1}")
    for s_ in (1, -1):
        axs[0].plot(t, s_ * np.full_like(t, fmax.max()), "k--", lw=0.8,
                    label="force limit" if s_ == 1 else None)
        axs[1].plot(t, s_ * np.full_like(t, vmax.max()), "k--", lw=0.8,
                    label="speed limit" if s_ == 1 else None)
    axs[0].set_ylabel("actuator force (N)")
    axs[1].set_ylabel("carriage speed (m/s)")
    axs[1].set_xlabel("time (s)")
    axs[0].legend(fontsize=8, ncol=4)
    axs[0].set_title(f"Limiting case: payload {limiting['payload_kg']:.3g} kg, cycle "
                     f"{limiting['cycle_time_s']:.4f} s (forces from the exact model)")
    for a in axs:
        a.grid(alpha=0.3)
    atomic_savefig(fig, path_forces, dpi=110)
    plt.close(fig)


def run(args) -> int:
    """Run ``lindelta cycle``; returns the exit status."""
    from . import __version__
    from ._util import jsonable
    from .io import OutputDir, atomic_open, atomic_write_json, atomic_write_text
    from .motion import PickPlaceCycle
    from .motion.timing import forces_along
    from .sizing import plot_sizing, sizing

    robot, spec, tr = load_cycle_config(args.config)
    try:
        check_work(robot, spec)
    except ConfigError as exc:
        raise ConfigError(f"{args.config}: {exc}", source=str(args.config), table=exc.table,
                          key=exc.key) from None
    except WorkspaceError as exc:      # the cycle does not fit even scaled to 1/1000
        raise WorkspaceError(f"{args.config}: [cycle]: {exc}") from None
    out = OutputDir(args.out, force=args.force)
    names = ["cycle.json", "cycle_table.md", "cycle_vs_payload.png", "cycle_forces.png",
             "cycle_timeseries.csv", "cycle_sizing.png"]
    paths = {n: out.file(n) for n in names}
    out.start()
    from ._jit import compile_seconds

    t0, c0 = time.perf_counter(), compile_seconds()
    geo = {k: spec[k] for k in ("height_up", "span", "height_down", "orientation_deg", "dwell",
                                "center", "blend_fraction")}
    f_max, v_max = spec["force_limit"], spec["speed_limit"]
    f_max = f_max[0] if len(f_max) == 1 else f_max
    v_max = v_max[0] if len(v_max) == 1 else v_max
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        try:
            rows = cycle_table(robot, f_max, v_max, spec["payloads"], **geo)
        except WorkspaceError as exc:
            raise WorkspaceError(f"{args.config}: {exc}") from None
    scaled = [str(w.message) for w in caught]
    elapsed = time.perf_counter() - t0
    limiting = max(rows, key=lambda r: r["cycle_time_s"])
    if limiting["cycle_time_s"] > MAX_CYCLE_S:   # slow where the force limit barely holds it
        raise ConfigError(f"{args.config}: [actuators]: with payload "
                          f"{limiting['payload_kg']:g} kg the cycle lasts "
                          f"{limiting['cycle_time_s']:.4g} s, "
                          f"{_samples_text(limiting['cycle_time_s'])}"
                          f"; lindelta computes cycles up to {MAX_CYCLE_S:g} s: raise the limits",
                          source=str(args.config), table="actuators")
    cyc = PickPlaceCycle(limiting["moves"][0].path, spec["dwell"], timed=limiting["moves"])
    t = np.linspace(0.0, cyc.duration, max(int(cyc.duration * SAMPLE_RATE), 200) + 1)
    q, qd, qdd, f = forces_along(limiting["robot"], cyc, t)

    class _Run:
        pass

    run_ = _Run()
    run_.t, run_.q, run_.qd, run_.f = t, q, qd, f
    size = sizing(run_, tr, limiting["robot"])
    verify = None
    if args.verify:
        verify = verify_payloads(rows, spec["dwell"], f_max)
    _plots(rows, limiting, paths["cycle_vs_payload.png"], paths["cycle_forces.png"], t, f, qd,
           spec)
    plot_sizing(run_, paths["cycle_sizing.png"], tr,
                title=f"Limiting case (payload {limiting['payload_kg']:.3g} kg): force against "
                      f"speed per axis")
    with atomic_open(paths["cycle_timeseries.csv"]) as fh:
        fh.write("t,x,y,z,q1,q2,q3,qd1,qd2,qd3,f1,f2,f3\n")
        p, _, _ = cyc.evaluate(t)
        for k in range(t.size):
            fh.write(",".join(f"{v:.9g}" for v in (t[k], *p[k], *q[k], *qd[k], *f[k])) + "\n")
    table = [{k: v for k, v in r.items() if k not in ("moves", "robot")} for r in rows]
    ok = verify is None or verify["ok"]
    doc = {"lindelta_version": __version__, "complete": ok, "source": str(args.config),
           "robot": robot.to_dict(), "actuators": {"force_limit_N": spec["force_limit"],
                                                   "speed_limit_m_s": spec["speed_limit"]},
           "cycle": {k: spec[k] for k in CYCLE}, "table": table,
           "limiting_case": {"payload_kg": limiting["payload_kg"], "sizing": size,
                             "peak_force_over_limit": float(np.abs(f).max() /
                                                            np.max(spec["force_limit"]))},
           "mujoco_check": verify, "warnings": sorted(set(scaled)), "elapsed_s": elapsed,
           "compile_s": compile_seconds() - c0}
    if not ok:
        doc["incomplete_reason"] = verify["message"]
    from .sizing import verdict

    motor = verdict(size)
    doc["limiting_case"]["motor_verdict"] = motor
    atomic_write_text(paths["cycle_table.md"], _table_md(rows, spec, robot) +
                      (f"\nLimiting case (payload {limiting['payload_kg']:.3g} kg), {motor}.\n"
                       if motor else ""))
    atomic_write_json(paths["cycle.json"], jsonable(doc, nonfinite="none"))
    out.finish()
    for r in rows:
        print(f"payload {r['payload_kg']:.3g} kg: cycle {r['cycle_time_s']:.4f} s, "
              f"{r['picks_per_minute']:.1f} picks/min")
    for w in sorted(set(scaled)):
        print(f"lindelta: warning: {w}")
    if motor:
        print(f"limiting case (payload {limiting['payload_kg']:.3g} kg), {motor}")
    if verify is not None:
        for v in verify["payloads"]:
            print(f"MuJoCo under CTC, payload {v['payload_kg']:.3g} kg: peak force "
                  f"{v['peak_force_over_limit']:.4f} of the limit, max tracking error "
                  f"{v['max_error_m'] * 1e3:.3f} mm" + ("" if v["ok"] else
                                                       " (outside the tolerance)"))
        if not ok:
            import sys

            print(f"lindelta: warning: {verify['message']}; {args.out}/cycle.json says "
                  f"\"complete\": false", file=sys.stderr)
            return 1
    return 0


#: what ``cycle --verify`` holds the MuJoCo replay to (docs/planning.md): the
#: peak force at most this fraction of the limit, and the tracking error
VERIFY_FORCE = 1.02
VERIFY_ERROR_M = 1e-4


def verify_payloads(rows, dwell, f_max, kp=1500.0, kv=200.0) -> dict:
    """:func:`verify_on_mujoco` for the cycle of every payload of ``rows``
    (:func:`cycle_table`), each held to :data:`VERIFY_FORCE` and
    :data:`VERIFY_ERROR_M`. Returns ``payloads`` (one dict each, with
    ``ok``), ``ok`` (all of them) and ``message`` (which ones fail and by
    how much, or None)."""
    from .motion import PickPlaceCycle

    out = []
    for r in rows:
        cyc = PickPlaceCycle(r["moves"][0].path, dwell, timed=r["moves"])
        v = verify_on_mujoco(r["robot"], cyc, f_max, kp=kp, kv=kv)
        v["payload_kg"] = r["payload_kg"]
        v["ok"] = bool(v["peak_force_over_limit"] <= VERIFY_FORCE and
                       v["max_error_m"] <= VERIFY_ERROR_M)
        out.append(v)
    bad = [v for v in out if not v["ok"]]
    msg = None
    if bad:
        msg = (f"the MuJoCo check is outside its tolerance (peak force <= {VERIFY_FORCE:g} of "
               f"the limit, tracking error <= {VERIFY_ERROR_M * 1e3:g} mm) for "
               f"{len(bad)} of {len(out)} payloads: " +
               "; ".join(f"{v['payload_kg']:.3g} kg: {v['peak_force_over_limit']:.4f}, "
                         f"{v['max_error_m'] * 1e3:.3f} mm" for v in bad))
    return {"payloads": out, "ok": not bad, "message": msg,
            "tolerance": {"peak_force_over_limit": VERIFY_FORCE, "max_error_m": VERIFY_ERROR_M},
            "controller": {"type": "ctc", "model": "rigid-rod (exact)", "kp": kp, "kv": kv,
                           "rate_hz": 1000.0}}


def verify_on_mujoco(robot: RobotParams, traj, f_max, kp=1500.0, kv=200.0):
    """Play a timed trajectory on the MuJoCo plant under CTC with the exact
    model: returns peak force over the limit and the tracking error."""
    from . import controllers, dynamics, plants, simulation

    from .motion.timing import HeldReference

    plant = plants.make_plant("mujoco", robot)
    ctc = controllers.ComputedTorque(dynamics.RigidRodModel(robot), kp=kp, kv=kv)
    p0 = traj.evaluate(np.array([0.0]))[0][0]
    ref = HeldReference(traj, 1e-3)
    res = simulation.simulate(plant, ctc, ref, duration=float(np.floor(traj.duration * 1000) / 1000),
                      control_rate=1000.0, start=p0)
    if not res.complete:
        raise LindeltaError(f"the MuJoCo check did not complete: {res.message}")
    fl = np.broadcast_to(np.asarray(f_max, dtype=float), (3,))
    return {"peak_force_over_limit": float((np.abs(res.f[:-1]) / fl).max()),
            "max_error_m": float(np.abs(res.p - res.p_ref).max()), "kp": kp, "kv": kv}
