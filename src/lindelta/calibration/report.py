"""Outputs of a calibration: TOML files, JSON/Markdown report, residual map."""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np

from .._util import read_toml, show
from ..schema import Field, Invalid, Schema, text
from ..errors import ConfigError, ParameterError
from ..io import atomic_savefig, atomic_write_text
from ..params import RobotParams
from ..geometry import GROUPS, NAMES, Geometry, GeometryErrors, param_kind


def _toml_value(v) -> str:
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, (int, float)):
        return repr(float(v))
    if isinstance(v, str):
        return json.dumps(v)
    return "[" + ", ".join(_toml_value(x) for x in v) + "]"


def _table(name: str, d: dict) -> str:
    return "\n".join([f"[{name}]"] + [f"{k} = {_toml_value(v)}" for k, v in d.items()]) + "\n"


def equivalent_robot(geometry: Geometry) -> RobotParams:
    """The RobotParams closest to a robot with errors: fitted tower angles,
    mean rail radius and mean rod length (what RobotParams can hold)."""
    r = geometry.robot
    th = np.degrees(geometry.th)
    return r.replace(a=float(np.mean(geometry.radius)), L=float(np.mean(geometry.L)),
                     tower_angles_deg=tuple(float(t) for t in th))


def write_robot_toml(path, geometry: Geometry, note: str = "") -> Path:
    """``[robot]`` of :func:`equivalent_robot`; loads with
    :func:`lindelta.config.load_robot`."""
    rob = equivalent_robot(geometry)
    desc = ("calibrated by lindelta calibrate: tower angles fitted, a and L the means of "
            "the fitted per-tower values; the full per-tower errors are in geometry.toml"
            + (f"; {note}" if note else ""))
    text = f"description = {json.dumps(desc)}\n\n" + _table("robot", rob.to_dict())
    return atomic_write_text(Path(path), text)


def write_geometry_toml(path, geometry: Geometry) -> Path:
    """Nominal ``[robot]`` plus ``[geometry_errors]`` (m, rad): read back with
    :func:`load_geometry`."""
    text = ("description = \"nominal robot and its fitted geometric errors (lindelta "
            "calibrate); SI units, m and rad\"\n\n" + _table("robot", geometry.robot.to_dict())
            + "\n" + _table("geometry_errors", geometry.errors.to_dict()))
    return atomic_write_text(Path(path), text)


def _table_check(v):
    if not isinstance(v, dict):
        raise Invalid(f"must be a table, got {show(v)}")
    return v


_table_check.kind = "table"
#: a geometry file (lindelta calibrate writes it; load_geometry reads it)
GEOMETRY_FILE = Schema(
    description=Field(text(), "", "", "free text"),
    robot=Field(_table_check, {}, "", "the nominal robot ([robot] keys)"),
    geometry_errors=Field(_table_check, {}, "m, rad", "the fitted geometric errors"),
).with_options(doc="a geometry file (lindelta calibrate)")


def load_geometry(path) -> Geometry:
    """A :class:`Geometry` from a TOML file with ``[robot]`` and
    ``[geometry_errors]`` (as :func:`write_geometry_toml` writes)."""
    from ..config import resolve_table, robot_from_table

    src = str(path)
    data = resolve_table(GEOMETRY_FILE, read_toml(Path(path), "geometry"), src, None)
    robot = robot_from_table(data["robot"], src)
    try:
        errors = GeometryErrors.from_dict(data["geometry_errors"], src)
    except (ParameterError, TypeError) as exc:
        raise ConfigError(f"{src}: {exc}", source=src) from None
    return Geometry(robot, errors)


# --------------------------------------------------------------------------- #
def _fmt(name, v):
    if param_kind(name) == "angle":
        return f"{math.degrees(v):+.5f} deg"
    return f"{v * 1e3:+.4f} mm"


def report_dict(result, extra: dict | None = None) -> dict:
    x = result.errors.to_vector()
    params = {}
    for j, n in enumerate(NAMES):
        unit = "rad" if param_kind(n) == "angle" else "m"
        params[n] = {"value": float(x[j]), "unit": unit,
                     "standard_error": result.std_errors.get(n),
                     "status": ("fitted" if n in result.ident.free else
                                "held at nominal" if n in result.ident.held else "not asked"),
                     "at_bound": n in result.at_bound}
    out = {"mode": result.mode, "n_residual_rows": int(result.residual_before.size),
           "parameters": params,
           "residual_rms_before_m": result.rms_before, "residual_rms_after_m": result.rms_after,
           "residual_max_before_m": float(np.abs(result.residual_before).max()),
           "residual_max_after_m": float(np.abs(result.residual_after).max()),
           "residual_sigma_m": result.sigma, "function_evaluations": result.nfev,
           "identifiability": result.ident.to_dict(), "solver_message": result.message}
    if extra:
        out.update(extra)
    return out


def report_markdown(result, extra_lines=()) -> str:
    id_ = result.ident
    lines = [f"# lindelta calibration report ({result.mode} mode)", "",
             f"- residual rows: {result.residual_before.size}",
             f"- residual RMS before: {result.rms_before * 1e6:.2f} um, after: "
             f"{result.rms_after * 1e6:.2f} um (max {np.abs(result.residual_before).max() * 1e6:.1f}"
             f" -> {np.abs(result.residual_after).max() * 1e6:.1f} um)",
             f"- identifiable: {id_.rank} of {len(id_.names)} asked; condition number "
             f"{id_.condition:.3g} (scaled by 1 mm / 0.5 deg)", ""]
    if id_.max_free is not None and id_.identifiable_directions > id_.max_free:
        lines[-1:-1] = [f"- at most {id_.max_free} parameters freed: the measurements give "
                        f"{id_.max_free + 1} distinct residual rows, and a fit must leave a "
                        f"residual to judge it by"]
    if id_.null_directions:
        lines += ["## Not identifiable from these measurements (held at nominal)", "",
                  "Held: " + ", ".join(id_.held), "", "Directions the data cannot see "
                  "(parameter combinations, scaled units):", ""]
        lines += [f"- {id_.describe_null(k)}" for k in range(len(id_.null_directions))]
        if id_.recognised:
            lines += ["", "Recognised in that space:", ""] + [f"- {r}" for r in id_.recognised]
        lines.append("")
    lines += ["## Parameters", "", "| parameter | value | standard error | status |",
              "|---|---|---|---|"]
    x = result.errors.to_vector()
    for j, n in enumerate(NAMES):
        if n not in id_.names:
            continue
        se = result.std_errors.get(n)
        se_s = _fmt(n, se).lstrip("+") if se is not None else "-"
        st = "fitted" if n in id_.free else "held"
        if n in result.at_bound:
            st += " (AT BOUND)"
        lines.append(f"| {n} | {_fmt(n, x[j])} | {se_s} | {st} |")
    lines += ["", *extra_lines, ""]
    return "\n".join(lines)


def residual_map(path, meas, result, title: str = "") -> Path:
    """Residual map: measured residual magnitude at each measurement's XY
    before and after the fit (um; poses at several heights share an XY, the
    largest is drawn on top), and the position error of the uncalibrated
    robot that the fitted model predicts over the workspace (the correction
    the calibration makes), at the mid height (full) or on the bed (probe)."""
    from matplotlib.figure import Figure  # no pyplot: no GUI backend, a faster import

    from .. import kinematics as kin
    from .plan import xy_radius

    n = meas.n
    rb = result.residual_before.reshape(n, -1)
    ra = result.residual_after.reshape(n, -1)
    full = rb.shape[1] == 3
    fig = Figure(figsize=(15, 4.8))
    axes = fig.subplots(1, 3)
    fig.subplots_adjust(left=0.05, right=0.96, wspace=0.35, top=0.82, bottom=0.12)
    xy = meas.p[:, :2] * 1e3
    lab = "|residual| (um)" if full else "|z residual| (um)"
    for ax, r, what in ((axes[0], rb, "before (nominal model)"), (axes[1], ra, "after the fit")):
        mag = (np.linalg.norm(r, axis=1) if full else np.abs(r[:, 0])) * 1e6
        o = np.argsort(mag)
        sc = ax.scatter(xy[o, 0], xy[o, 1], c=mag[o], cmap="viridis", s=45, edgecolors="k",
                        linewidths=0.3)
        fig.colorbar(sc, ax=ax).set_label(lab)
        ax.set_title(f"measured, {what}\nRMS {math.sqrt(np.mean(r * r)) * 1e6:.1f} um "
                     f"per residual component", fontsize=10)
    robot = result.geometry.robot
    z = meas.p[:, 2].mean() if not full else 0.5 * (robot.z_min + robot.z_max)
    rad = 0.95 * xy_radius(robot)
    g = np.linspace(-rad, rad, 61)
    X, Y = np.meshgrid(g, g)
    inside = np.hypot(X, Y) <= rad
    pts = np.column_stack([X[inside], Y[inside], np.full(inside.sum(), z)])
    moved = result.geometry.forward(kin.inverse(robot, pts)) - pts
    E = np.full(X.shape, np.nan)
    E[inside] = (np.linalg.norm(moved, axis=1) if full else np.abs(moved[:, 2])) * 1e6
    cs = axes[2].contourf(X * 1e3, Y * 1e3, E, levels=15, cmap="magma")
    fig.colorbar(cs, ax=axes[2]).set_label("predicted error (um)" if full else
                                           "predicted z error (um)")
    axes[2].set_title(f"fitted model: error of the uncalibrated\nrobot at z = {z:.3f} m",
                      fontsize=10)
    for ax in axes:
        ax.set_aspect("equal")
        ax.set_xlabel("x (mm)")
        ax.set_ylabel("y (mm)")
        ax.set_xlim(-rad * 1.1e3, rad * 1.1e3)
        ax.set_ylim(-rad * 1.1e3, rad * 1.1e3)
    fig.suptitle(title or f"calibration residuals, {result.mode} mode, {n} measurements")
    out = atomic_savefig(fig, Path(path), dpi=100)
    return out


__all__ = ["equivalent_robot", "write_robot_toml", "write_geometry_toml", "load_geometry",
           "report_dict", "report_markdown", "residual_map", "GROUPS"]
