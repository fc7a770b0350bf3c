"""The firmware's delta model (Klipper's ``kinematics: delta``), written from
its documentation, and the lindelta <-> Klipper frame mapping.

Klipper (docs: Config_Reference "delta", Delta_Calibrate) describes a delta
by ``delta_radius`` (radius of the circle of the three towers, i.e. the
horizontal distance rail - carriage joint - effector joint minus the joint
offsets), per stepper ``angle`` (deg), ``arm_length`` and ``position_endstop``
(distance from nozzle to bed with the nozzle at the centre of the build area
when the endstop triggers). Z points up, the bed is z = 0, the carriages are
above the effector. The tower rails are vertical; the tower circle is centred
on the origin.

Frame mapping (``docs/calibration.md``): a rotation by 180 deg about Y plus a
shift,

    x_K = -x,   y_K = y,   z_K = z_bed - z,

with ``z_bed`` the lindelta z of Klipper's bed plane. A lindelta tower at
angle theta is at Klipper angle 180 - theta; lindelta's default towers
(210, 330, 90) deg land on Klipper's defaults with stepper_a = tower 2,
stepper_b = tower 1, stepper_c = tower 3 (:data:`STEPPER_OF_TOWER`).

Carriage travel: lindelta's commanded slider coordinate q grows from the base
(Klipper's top, where the endstops are) towards the platform. A carriage at
lindelta q is at Klipper carriage height ``h = h_end - (q - q_home)``, with
``q_home`` the commanded q at the endstop and ``h_end = position_endstop +
sqrt(arm^2 - delta_radius^2)`` the carriage height at the endstop.

Internally everything is SI (m, rad); :func:`printer_cfg` writes mm and deg.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from ..errors import ParameterError, WorkspaceError
from ..params import RobotParams
from ..geometry import trilaterate

#: Klipper stepper section of lindelta tower i (index 0..2).
STEPPER_OF_TOWER = ("stepper_b", "stepper_a", "stepper_c")
#: The 6 parameters of the firmware's basic calibration (DELTA_CALIBRATE):
#: 3 endstops, the radius and 2 tower angles (the angle of lindelta tower 3,
#: Klipper's stepper_c, is held: a rotation about Z is invisible to the bed).
FIRMWARE6 = ("endstop_1", "endstop_2", "endstop_3", "delta_radius", "angle_1", "angle_2")
ALL10 = ("endstop_1", "endstop_2", "endstop_3", "delta_radius", "angle_1", "angle_2",
         "angle_3", "arm_1", "arm_2", "arm_3")


@dataclass(frozen=True)
class KlipperDelta:
    """Klipper's delta parameters, SI units, towers in lindelta order.

    Parameters
    ----------
    delta_radius : float, m
    angles : (3,) rad, Klipper-frame tower angles
    arms : (3,) m, ``arm_length`` per tower
    endstops : (3,) m, ``position_endstop`` per tower
    z_bed : float, m, lindelta z of Klipper's z = 0
    q_home : float, m, lindelta commanded slider coordinate at the endstop
    """

    delta_radius: float
    angles: tuple
    arms: tuple
    endstops: tuple
    z_bed: float
    q_home: float = 0.0
    _v: dict = field(default=None, init=False, repr=False, compare=False)

    # ------------------------------------------------------------------ #
    @classmethod
    def nominal(cls, robot: RobotParams, z_bed: float, q_home: float = 0.0) -> "KlipperDelta":
        """The Klipper configuration of the nominal (error-free) robot."""
        ang = tuple(math.radians(180.0 - t) for t in robot.tower_angles_deg)
        R, L = robot.R, robot.L
        end = z_bed - q_home - math.sqrt(L * L - R * R)
        return cls(R, ang, (L, L, L), (end, end, end), float(z_bed), float(q_home))

    def vector(self, names) -> np.ndarray:
        return np.array([self._get(n) for n in names])

    def _get(self, n):
        if n == "delta_radius":
            return self.delta_radius
        g, i = n.rsplit("_", 1)
        return {"endstop": self.endstops, "angle": self.angles, "arm": self.arms}[g][int(i) - 1]

    def with_vector(self, names, x) -> "KlipperDelta":
        d = {"delta_radius": self.delta_radius, "endstop": list(self.endstops),
             "angle": list(self.angles), "arm": list(self.arms)}
        for n, v in zip(names, x):
            if n == "delta_radius":
                d["delta_radius"] = float(v)
            else:
                g, i = n.rsplit("_", 1)
                d[g][int(i) - 1] = float(v)
        return KlipperDelta(d["delta_radius"], tuple(d["angle"]), tuple(d["arm"]),
                            tuple(d["endstop"]), self.z_bed, self.q_home)

    # ------------------------------------------------------------------ #
    def towers_k(self) -> np.ndarray:
        """Tower xy in Klipper's frame, (3, 2) m."""
        a = np.array(self.angles)
        return self.delta_radius * np.stack([np.cos(a), np.sin(a)], axis=1)

    def _h_end(self) -> np.ndarray:
        arms = np.array(self.arms)
        return np.array(self.endstops) + np.sqrt(arms ** 2 - self.delta_radius ** 2)

    def to_klipper(self, p) -> np.ndarray:
        p = np.atleast_2d(np.asarray(p, dtype=float))
        return np.column_stack([-p[:, 0], p[:, 1], self.z_bed - p[:, 2]])

    def from_klipper(self, pk) -> np.ndarray:
        pk = np.atleast_2d(np.asarray(pk, dtype=float))
        return np.column_stack([-pk[:, 0], pk[:, 1], self.z_bed - pk[:, 2]])

    def inverse(self, p) -> np.ndarray:
        """Commanded lindelta slider positions q (N, 3) m that the firmware
        sends for lindelta platform targets p (N, 3) m."""
        pk = self.to_klipper(p)
        T = self.towers_k()
        arms = np.array(self.arms)
        dx = T[None, :, 0] - pk[:, 0:1]
        dy = T[None, :, 1] - pk[:, 1:2]
        disc = arms[None] ** 2 - dx ** 2 - dy ** 2
        if not (disc > 0).all():
            raise WorkspaceError("a target is out of reach of the firmware model's arms")
        h = pk[:, 2:3] + np.sqrt(disc)
        return self.q_home + self._h_end()[None] - h

    def forward(self, q) -> np.ndarray:
        """Lindelta platform positions (N, 3) m that the firmware believes the
        commanded slider positions q (N, 3) m reach."""
        q = np.atleast_2d(np.asarray(q, dtype=float))
        h = self._h_end()[None] - (q - self.q_home)
        T = self.towers_k()
        S = np.empty((q.shape[0], 3, 3))
        S[:, :, 0] = T[None, :, 0]
        S[:, :, 1] = T[None, :, 1]
        S[:, :, 2] = h
        pk = trilaterate(S, np.array(self.arms), np.array([0.0, 0.0, -1.0]))
        return self.from_klipper(pk)

    def mapped_tower(self, i: int) -> str:
        return STEPPER_OF_TOWER[i]


# --------------------------------------------------------------------------- #
def fit_klipper(start: KlipperDelta, names, q, target, rows: str = "xyz",
                offset: bool = False):
    """Least-squares fit of Klipper parameters ``names``.

    Residual: ``forward(q) - target`` (rows "xyz"), or only its z (rows "z"):
    the firmware's own calibration makes the probed points' z equal the bed.
    With ``offset`` the residual is ``forward(q) + (ox, oy, 0) - target`` with
    the XY offset (ox, oy) of the tower circle fitted too (lindelta frame, m):
    Klipper's circle is centred on its origin, so the offset cannot be
    exported; it only shifts the print.

    Returns (KlipperDelta, scipy OptimizeResult); with ``offset``
    (KlipperDelta, (ox, oy), OptimizeResult).
    """
    from scipy.optimize import least_squares

    names = tuple(names)
    sel = slice(None) if rows == "xyz" else slice(2, 3)
    n = len(names)
    x0 = np.concatenate([start.vector(names), np.zeros(2 if offset else 0)])
    scale = np.array([math.radians(0.5) if n_.startswith("angle") else 1e-3 for n_ in names]
                     + [1e-3] * (2 if offset else 0))

    def fun(x):
        k = start.with_vector(names, x[:n])
        with np.errstate(invalid="ignore"):     # a trial beyond reach: non-finite, replaced
            p = k.forward(q)
        if offset:
            p = p + np.array([x[n], x[n + 1], 0.0])
        r = (p - target)[:, sel].ravel()
        return np.where(np.isfinite(r), r, 1.0)

    res = least_squares(fun, x0, x_scale=scale, method="lm", xtol=1e-14, ftol=1e-14,
                        gtol=1e-14, max_nfev=2000)
    k = start.with_vector(names, res.x[:n])
    if offset:
        return k, (float(res.x[n]), float(res.x[n + 1])), res
    return k, res


@dataclass
class KlipperExport:
    """The Klipper configuration of a fitted robot and what it leaves.

    Attributes
    ----------
    config : KlipperDelta
    offset : (2,) m, XY offset of the tower circle the configuration leaves
        (lindelta frame): the print lands shifted by it, undistorted
    shape_error : (N,) m, position error over the grid after removing the
        offset, ``|FK(IK_K(p)) - p - offset|``
    position_error : (N,) m, the same with the offset
    bed_z_error : (M,) m, z error on the bed grid
    """

    config: KlipperDelta
    offset: tuple
    shape_error: np.ndarray
    position_error: np.ndarray
    bed_z_error: np.ndarray


def best_klipper(geometry, grid, z_bed: float, q_home: float = 0.0, bed=None) -> KlipperExport:
    """The Klipper configuration (all 10 parameters) that best reproduces the
    robot with errors ``geometry`` over the platform positions ``grid``
    (N, 3) m: fitted to that model's forward kinematics of the nominal
    commanded sliders, with the XY offset of the tower circle (which Klipper
    cannot express: its circle is centred on its origin) fitted as well and
    left out of the configuration. Forcing the offset to zero would make the
    10 values distort the print to shift it (measured: 43 um shape error and
    arm lengths 0.8 mm off, against 4 um with the offset free).

    ``bed`` (M, 3) m: points of the bed plane for :attr:`KlipperExport.bed_z_error`
    (default: the grid's points, moved to ``z_bed``)."""
    start = KlipperDelta.nominal(geometry.robot, z_bed, q_home)
    q = start.inverse(grid)
    p_true = geometry.forward(q)
    k, off, _ = fit_klipper(start, ALL10, q, p_true, offset=True)
    o3 = np.array([off[0], off[1], 0.0])
    reached = geometry.forward(k.inverse(grid))
    if bed is None:
        bed = np.column_stack([grid[:, :2], np.full(grid.shape[0], z_bed)])
    bz = geometry.forward(k.inverse(bed))[:, 2] - z_bed
    return KlipperExport(k, off, np.linalg.norm(reached - grid - o3, axis=1),
                         np.linalg.norm(reached - grid, axis=1), bz)


def bed_through(k: KlipperDelta, q, z_bed: float) -> np.ndarray:
    """z (m, lindelta frame) minus the bed at which the firmware configuration
    ``k`` believes the commanded sliders q (N, 3) put the platform: at probe
    triggers, the bed as that configuration sees it (0 on a flat bed)."""
    return k.forward(q)[:, 2] - z_bed


def printer_cfg(k: KlipperDelta, comments=()) -> str:
    """A Klipper ``printer.cfg`` fragment (mm, deg) of ``k``."""
    lines = ["# Klipper printer.cfg fragment written by 'lindelta calibrate'.",
             "# Frame: x_K = -x, y_K = y, z_K = z_bed - z (lindelta base frame, m -> mm);",
             f"# z_bed = {k.z_bed:.6g} m, endstops at commanded q = {k.q_home:.6g} m.",
             "# Tower mapping: stepper_a = lindelta tower 2, stepper_b = tower 1, "
             "stepper_c = tower 3."]
    lines += [f"# {c}" for c in comments]
    lines += ["", "[printer]", "kinematics: delta",
              f"delta_radius: {1e3 * k.delta_radius:.4f}", ""]
    for sec in ("stepper_a", "stepper_b", "stepper_c"):
        i = STEPPER_OF_TOWER.index(sec)
        ang = math.degrees(k.angles[i]) % 360.0
        lines += [f"[{sec}]", f"position_endstop: {1e3 * k.endstops[i]:.4f}",
                  f"arm_length: {1e3 * k.arms[i]:.4f}", f"angle: {ang:.5f}", ""]
    return "\n".join(lines)


def _klipper_names(names) -> str:
    words = []
    if any(n.startswith("endstop") for n in names):
        words.append("the 3 position_endstop")
    if "delta_radius" in names:
        words.append("delta_radius and the angles of stepper_a and stepper_b")
    if "arm_1" in names:
        words.append("the 3 arm_length")
    return ", ".join(words) or "nothing (too few measurements)"


def _probe_gap_note(kinds: set, ex_names: tuple) -> str:
    """What of lindelta's probe fit the exported values do not carry, for the
    fragment's comment: the kinds it freed that the export leaves nominal. On
    probe heights alone a radial rail tilt and a rod-length difference bend
    the bed alike, so the fit may have put either into the other: the note
    names what was freed, not what the robot has."""
    carried = {"dq0", "da", "dtheta"} | ({"dL"} if "arm_1" in ex_names else set())
    left = sorted(kinds - carried)
    if not left:
        return ""
    return (f"; the difference is what the fit freed and Klipper's values do not carry: "
            f"{', '.join(left)}; on probe heights alone rail tilts and unequal rods look "
            f"alike, so this does not tell which the printer has")


def klipper_export(robot, meas, res, zb, q_home: float = 0.0) -> dict:
    """The Klipper fragment of a fit and what it leaves (docs/calibration.md,
    section 6): ``meas`` the Measurements, ``res`` the FitResult of them. Probe mode: the firmware's own 6 parameters fitted to the
    probe heights (what the data determine; Klipper's DELTA_CALIBRATE);
    full mode: the 10 values that best reproduce the fitted robot over the
    workspace grid, with the tower circle's XY offset left free and reported.

    Returns a dict: ``config`` (KlipperDelta), ``cfg`` (comments -> the
    printer.cfg text), ``comments``, ``fw6`` and ``json`` (report entries),
    and in full mode ``offset`` ((2,) m, lindelta frame)."""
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
            f"about Z is invisible to a bed), what the probe data determine"
            + ("; the arm lengths come from the bed's curvature alone, may absorb rail tilts "
               "and set the XY scale: check a printed part" if "arm_1" in ex_names else ""),
            f"bed through these values: {rms(bed) * 1e6:.1f} um RMS, "
            f"{np.abs(bed).max() * 1e6:.1f} um max over the {meas.n} probed points "
            f"(lindelta's {len(res.ident.free)}-parameter model: {res.rms_after * 1e6:.1f} um "
            f"RMS{_probe_gap_note(kinds, ex_names)}); "
            f"XY scale and height-dependent errors are not seen by a probe"]
        js = {"source": "Klipper's model fitted to the probe heights",
              "parameters": list(ex_names),
              "bed_rms_m": rms(bed), "bed_max_m": float(np.abs(bed).max()),
              "model_bed_rms_m": res.rms_after}
        return {"config": kex, "cfg": lambda c: printer_cfg(kex, c), "comments": comments,
                "fw6": fw6, "json": js}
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
    return {"config": ex.config, "offset": ex.offset, "cfg": lambda c: printer_cfg(ex.config, c),
            "comments": comments, "fw6": fw6, "json": js}


def check_q_home(robot: RobotParams, q_home: float) -> float:
    q_home = float(q_home)
    if not math.isfinite(q_home) or abs(q_home) > 10 * (robot.L + robot.z_max):
        raise ParameterError(f"q_home = {q_home!r} m is not a plausible slider position "
                             f"(SI units, m)")
    return q_home
