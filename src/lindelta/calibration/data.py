"""Measurement CSV formats and their checks.

Full 3-D mode (laser tracker, camera, CMM), one row per pose::

    q1_m,q2_m,q3_m,x_m,y_m,z_m
    0.1523,0.1611,0.1498,0.0102,-0.0311,0.4012

``q*_m`` the commanded slider positions (the controller's encoder values),
``x_m, y_m, z_m`` the measured platform position in the robot's base frame.

Probe mode (bed probing, as printers do), one row per probed point::

    x_m,y_m,z_m
    0.0500,0.0000,0.4498

``x_m, y_m`` the commanded XY of the probed point and ``z_m`` the commanded
platform z at which the probe triggered, all as the nominal (uncalibrated)
firmware commanded them; the bed is the plane z = z_bed.

Units are metres. Other columns are ignored; a header such as ``x_mm``, or
one that looks like a known column but is not (``q1``, ``x``), is refused. A
UTF-8 byte-order mark before the header is skipped.

Frame: lindelta's base frame, unless the file says ``# frame: klipper`` (or
``--frame klipper``): then x_m, y_m, z_m are Klipper's coordinates (m), mapped
by ``x = -x_K, y = y_K, z = z_bed - z_K``; the slider columns stay lindelta's
commanded q of towers 1, 2, 3.
"""

from __future__ import annotations

import csv
import math
import re
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from .. import kinematics as kin
from .._util import read_bounded
from ..errors import ConfigError, WorkspaceError
from ..io import atomic_write_text
from ..params import RobotParams

FULL_COLUMNS = ("q1_m", "q2_m", "q3_m", "x_m", "y_m", "z_m")
PROBE_COLUMNS = ("x_m", "y_m", "z_m")
#: tolerance on the workspace limits for measured points (errors move them), m
WORKSPACE_TOL = 0.005
#: a measured position this far (m) from the nominal FK of its sliders does
#: not belong to the robot
MISMATCH_TOL = 0.02
#: the frames a measurement file may be written in: lindelta's base frame, or
#: Klipper's (x_K = -x, y_K = y, z_K = z_bed - z; docs/calibration.md)
FRAMES = ("lindelta", "klipper")
_FRAME_LINE = re.compile(r"^#\s*frame\s*[:=]\s*([A-Za-z_]+)\s*$", re.IGNORECASE)
#: a header that looks like one lindelta reads but is not (q1, x, z_in, q2_deg)
_LOOKALIKE = re.compile(r"^(q[123]|x|y|z)(_[A-Za-z]*)?$", re.IGNORECASE)
#: bounds of a measurement file: rows, and bytes read (checked before the work)
MAX_MEASUREMENTS = 20_000
MAX_FILE_BYTES = 4_000_000
#: cost of a fit per measurement row (s), for the bound's message: measured
#: 0.1-0.2 ms per row at 2,000-8,000 rows (full and probe, 18 parameters,
#: the shared 2-core machine)
FIT_SECONDS_PER_ROW = 2e-4


@dataclass
class Measurements:
    """Measurements of one mode.

    Attributes
    ----------
    mode : "full" or "probe"
    q : (N, 3) m, commanded sliders (probe: nominal IK of the commanded point)
    p : (N, 3) m, measured positions (full) or commanded points (probe)
    source : str
    """

    mode: str
    q: np.ndarray
    p: np.ndarray
    source: str = "<array>"
    #: the frame the file was written in, and whether it said so (--frame or
    #: a '# frame:' line); p is in lindelta's frame either way
    frame: str = "lindelta"
    frame_declared: bool = False
    #: what the user should know about the file (printed, and in the report)
    warnings: list = field(default_factory=list)

    @property
    def n(self) -> int:
        return self.q.shape[0]


def _read_text(path: Path, src: str) -> str:
    raw = read_bounded(path, MAX_FILE_BYTES, "measurement file", lambda size: (
        f"more than {MAX_FILE_BYTES // 1_000_000} MB; a measurement file holds at most "
        f"{MAX_MEASUREMENTS} rows (a few hundred are plenty, docs/calibration.md)"))
    try:
        return raw.decode("utf-8-sig")      # a BOM before the header is not part of it
    except UnicodeDecodeError as exc:
        raise ConfigError(f"{src}: not UTF-8 text (byte {exc.start}): a measurement file is a "
                          f"CSV text file", source=src) from None


def _declared_frame(comments, src):
    """The frame a ``# frame: NAME`` comment line declares, or None."""
    found = None
    for line in comments:
        m = _FRAME_LINE.match(line)
        if not m:
            continue
        name = m.group(1).lower()
        if name not in FRAMES:
            raise ConfigError(f"{src}: '# frame: {m.group(1)}': the frame must be one of "
                              f"{', '.join(FRAMES)}", source=src, key="frame")
        if found is not None and name != found:
            raise ConfigError(f"{src}: the file declares two frames ({found}, {name})",
                              source=src, key="frame")
        found = name
    return found


def read_measurements(path, robot: RobotParams, mode: str | None = None,
                      z_bed: float | None = None, frame: str | None = None) -> Measurements:
    """Read and check a measurement CSV (module docstring for the formats).

    ``mode`` None: full if the slider columns are present, else probe.
    ``frame`` None: what the file declares (a ``# frame: klipper`` line),
    else lindelta's frame; given and different from the file's declaration:
    refused.

    Raises
    ------
    ConfigError
        unreadable file, missing or unknown look-alike columns, non-numbers,
        millimetre values, a frame given twice differently.
    WorkspaceError
        points outside the workspace, or positions that do not match their
        sliders.
    """
    path = Path(path)
    src = str(path)
    text = _read_text(path, src)
    lines = [line for line in text.splitlines() if line.strip()]
    comments = [line.strip() for line in lines if line.lstrip().startswith("#")]
    rows = list(csv.reader(line for line in lines if not line.lstrip().startswith("#")))
    if not rows:
        raise ConfigError(f"{src}: empty measurement file; expected a header row "
                          f"{','.join(FULL_COLUMNS)} (full) or {','.join(PROBE_COLUMNS)} (probe)",
                          source=src)
    declared = _declared_frame(comments, src)
    if frame is not None and frame not in FRAMES:
        raise ConfigError(f"frame must be one of {', '.join(FRAMES)}, got {frame!r}",
                          source=src, key="frame")
    if frame is not None and declared is not None and frame != declared:
        raise ConfigError(f"{src}: the file declares '# frame: {declared}' but --frame {frame} "
                          f"was given; remove one", source=src, key="frame")
    use_frame = frame or declared or "lindelta"
    header = [h.strip() for h in rows[0]]
    mm = [h for h in header if h.endswith("_mm")]
    if mm:
        raise ConfigError(f"{src}: column {mm[0]!r} is in millimetres; lindelta reads metres "
                          f"(rename it {mm[0][:-3]}_m and divide the values by 1000)",
                          source=src, key=mm[0])
    odd = [h for h in header if _LOOKALIKE.match(h) and h not in FULL_COLUMNS]
    if odd:
        raise ConfigError(f"{src}: column {odd[0]!r} is not one lindelta reads; the headers are "
                          f"{','.join(FULL_COLUMNS)} (full mode) or {','.join(PROBE_COLUMNS)} "
                          f"(probe mode), in metres", source=src, key=odd[0])
    if len(rows) - 1 > MAX_MEASUREMENTS:
        raise ConfigError(f"{src}: {len(rows) - 1} measurement rows; at most "
                          f"{MAX_MEASUREMENTS} are read (a fit costs about "
                          f"{FIT_SECONDS_PER_ROW * (len(rows) - 1):.0f} s at that size; a few "
                          f"hundred planned poses are plenty)", source=src)
    if mode is None:
        mode = "full" if all(c in header for c in FULL_COLUMNS[:3]) else "probe"
    if mode not in ("full", "probe"):
        raise ConfigError(f"{src}: mode must be 'full' or 'probe', got {mode!r}", source=src)
    need = FULL_COLUMNS if mode == "full" else PROBE_COLUMNS
    missing = [c for c in need if c not in header]
    if missing:
        raise ConfigError(f"{src}: {mode}-mode measurements need the columns "
                          f"{','.join(need)}; missing {','.join(missing)} (found "
                          f"{','.join(header) or 'none'})", source=src, key=missing[0])
    cols = [header.index(c) for c in need]
    data = np.empty((len(rows) - 1, len(need)))
    for k, row in enumerate(rows[1:]):
        if len(row) < len(header):
            raise ConfigError(f"{src}: row {k + 2} has {len(row)} values, the header "
                              f"{len(header)}", source=src)
        for j, c in enumerate(cols):
            try:
                v = float(row[c])
            except ValueError:
                raise ConfigError(f"{src}: row {k + 2}, column {need[j]}: {row[c]!r} is not a "
                                  f"number", source=src, key=need[j]) from None
            if not math.isfinite(v):
                raise ConfigError(f"{src}: row {k + 2}, column {need[j]}: {row[c]!r} is not "
                                  f"finite", source=src, key=need[j])
            data[k, j] = v
    if data.shape[0] == 0:
        raise ConfigError(f"{src}: no measurement rows after the header", source=src)
    pos = data[:, 3:] if mode == "full" else data
    if use_frame == "klipper":
        _looks_like_mm(robot, pos, need[-3:], src)
        pos = from_klipper_frame(pos, robot.z_max if z_bed is None else z_bed)
    declared_any = frame is not None or declared is not None
    if mode == "full":
        try:
            m = check_full(robot, data[:, :3], pos, src)
        except WorkspaceError as exc:
            if declared_any:
                raise
            raise WorkspaceError(str(exc) + _frame_hint(robot, data[:, :3], pos, z_bed)) \
                from None
    else:
        m = check_probe(robot, pos, z_bed, src)
        if not declared_any:
            m.warnings.append(
                f"{src} does not declare its frame, and probe heights cannot tell lindelta's "
                f"frame from its mirror image (Klipper's frame has x_K = -x): read in "
                f"lindelta's frame. If x_m, y_m, z_m are Klipper coordinates, pass --frame "
                f"klipper (a mirrored reading fits as well and exports a configuration that "
                f"makes the bed worse); add '# frame: lindelta' to silence this")
    m.frame = use_frame
    m.frame_declared = declared_any
    return m


def _frame_hint(robot, q, pos, z_bed) -> str:
    """A hint when the rows fit the robot in another frame, else ''."""
    zb = robot.z_max if z_bed is None else z_bed
    for what, alt in (("Klipper-frame coordinates (pass --frame klipper)",
                       from_klipper_frame(pos, zb)),
                      ("mirrored in x, as Klipper's x_K = -x is (pass --frame klipper with "
                       "Klipper's z, or negate x_m)", pos * np.array([-1.0, 1.0, 1.0]))):
        try:
            check_full(robot, q, alt)
        except (WorkspaceError, ConfigError):
            continue
        return f"; the rows fit this robot if they are {what}"
    return ""


def from_klipper_frame(pk, z_bed: float) -> np.ndarray:
    """lindelta base-frame points (N, 3) m of Klipper-frame points pk (N, 3) m:
    ``x = -x_K, y = y_K, z = z_bed - z_K`` (docs/calibration.md, section 6)."""
    pk = np.asarray(pk, dtype=float)
    return np.column_stack([-pk[:, 0], pk[:, 1], z_bed - pk[:, 2]])


def to_klipper_frame(p, z_bed: float) -> np.ndarray:
    """Klipper-frame points of lindelta points p (N, 3) m (the same map: it is
    its own inverse)."""
    return from_klipper_frame(p, z_bed)


def _looks_like_mm(robot: RobotParams, arr, names, src):
    size = robot.a + robot.L + robot.z_max
    big = np.abs(arr) > 3.0 * size
    if big.any():
        k, j = np.argwhere(big)[0]
        raise ConfigError(
            f"{src}: row {k + 2}, column {names[j]} = {arr[k, j]:.6g} is more than 3x the "
            f"robot's size ({size:.3g} m): it looks like millimetres; lindelta reads metres",
            source=src, key=names[j])


def _check_points(robot, p, src, what):
    for k, x in enumerate(p):
        if not (robot.z_min - WORKSPACE_TOL <= x[2] <= robot.z_max + WORKSPACE_TOL):
            raise WorkspaceError(
                f"{src}: row {k + 2}: {what} z = {x[2]:.6g} m is outside the workspace "
                f"z in [{robot.z_min}, {robot.z_max}] m (+-{WORKSPACE_TOL} m)")
        xc = x.copy()
        xc[2] = min(max(x[2], robot.z_min), robot.z_max)
        chk = kin.check_point(robot, xc, cond_max=kin.COND_MAX)
        if not chk.ok:
            raise WorkspaceError(f"{src}: row {k + 2}: {what} {x.tolist()} m is outside the "
                                 f"workspace: {chk.reason}")


def check_full(robot, q, p, src="<array>") -> Measurements:
    """Check full-mode measurements (q, p each (N, 3) m)."""
    q = np.asarray(q, dtype=float)
    p = np.asarray(p, dtype=float)
    _looks_like_mm(robot, np.column_stack([q, p]), FULL_COLUMNS, src)
    _check_points(robot, p, src, "measured position")
    try:
        p_nom = kin.forward(robot, q)
    except WorkspaceError:
        for k in range(q.shape[0]):
            try:
                kin.forward(robot, q[k])
            except WorkspaceError:
                raise WorkspaceError(f"{src}: row {k + 2}: sliders q = {q[k].tolist()} m have "
                                     f"no forward kinematics on this robot (outside the "
                                     f"workspace)") from None
        raise
    gap = np.linalg.norm(p_nom - p, axis=1)
    if gap.max() > MISMATCH_TOL:
        k = int(np.argmax(gap))
        raise WorkspaceError(
            f"{src}: row {k + 2}: the measured position is {gap[k] * 1e3:.3g} mm from where the "
            f"nominal robot puts sliders q = {q[k].tolist()} m (allowed {MISMATCH_TOL * 1e3:g} "
            f"mm): the row does not belong to this robot, or the columns are swapped or in "
            f"another frame")
    return Measurements("full", q, p, src)


def check_probe(robot, xyz, z_bed=None, src="<array>") -> Measurements:
    """Check probe-mode measurements (xyz (N, 3) m: commanded x, y and trigger z)."""
    xyz = np.asarray(xyz, dtype=float)
    _looks_like_mm(robot, xyz, PROBE_COLUMNS, src)
    _check_points(robot, xyz, src, "probed point")
    zb = robot.z_max if z_bed is None else z_bed
    far = np.abs(xyz[:, 2] - zb) > MISMATCH_TOL
    if far.any():
        k = int(np.argmax(far))
        raise WorkspaceError(f"{src}: row {k + 2}: trigger height z = {xyz[k, 2]:.6g} m is more "
                             f"than {MISMATCH_TOL * 1e3:g} mm from the bed z_bed = {zb:.6g} m; "
                             f"set --bed-z to the bed's height in the robot frame")
    return Measurements("probe", kin.inverse(robot, xyz), xyz, src)


def write_csv(path, columns, arr, comment: str | None = None) -> Path:
    lines = []
    if comment:
        lines += [f"# {c}" for c in comment.splitlines()]
    lines.append(",".join(columns))
    for row in np.atleast_2d(arr):
        lines.append(",".join(f"{v:.9g}" for v in row))
    return atomic_write_text(Path(path), "\n".join(lines) + "\n")
