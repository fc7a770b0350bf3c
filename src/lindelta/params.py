"""Robot parameters: one frozen, validated dataclass.

Conventions (``docs/conventions.md``, stated once here and in ``docs/derivations.md``):

* Base frame O-XYZ at the centre of the base triangle, Z normal to the base and
  pointing towards the platform; platform positions have z > 0.
* Linear delta: all rails are parallel to Z, ``u_i = (0, 0, 1)``.
* Rail i stands at angle ``theta_i`` about Z, ``e_i = (cos theta_i, sin theta_i, 0)``;
  default angles (210, 330, 90) degrees.
* ``A_i = a e_i``; slider joint ``B_i = A_i + q_i u``; carriage joint
  ``C_i = B_i - c e_i``; platform joint ``D_i = P + d e_i``; ``|D_i - C_i| = L``.
* Each limb is a parallelogram of TWO rods; ``m_l`` is the mass of ONE rod.
* Gravity is a vector; the paper's robot is wall-mounted, g = (0, -9.81, 0).

SI units everywhere (m, kg, m/s^2, degrees only for the tower angles).
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass, field

import numpy as np

from ._util import real_number
from .errors import ParameterError

#: Layout of the packed parameter vector that the compiled kernels read.
#: ``R = a - c - d`` is the radius of the equivalent sphere centres.
#: The physical limits follow: the rail stroke of rails 1, 2, 3 (a stroke
#: limit that is not given is -inf / +inf), then the joint ranges (rad).
PACK_FIELDS = (
    "R", "L", "e1x", "e1y", "e2x", "e2y", "e3x", "e3y",
    "z_min", "z_max", "m_p", "m_s", "m_l", "m_load", "gx", "gy", "gz",
    "q_min1", "q_min2", "q_min3", "q_max1", "q_max2", "q_max3",
    "incline_min", "incline_max", "skew_max",
    "a", "c", "d", "w", "rod_radius", "rail_radius",
)
#: Index of each packed field, for the kernels.
PACK = {name: k for k, name in enumerate(PACK_FIELDS)}
#: ``RobotParams.packed`` holds the first N_DYNAMICS fields (up to gz), what
#: the kinematics and dynamics kernels read; ``packed_workspace`` all of them.
N_DYNAMICS = 17

#: Rods longer than this (m) are taken for a robot given in millimetres.
MAX_ROD_LENGTH = 5.0
#: Carriage stops and workspace heights farther than this from the base
#: (m) are taken for a robot given in millimetres.
MAX_POSITION = 50.0
#: A platform, carriage or payload heavier than this (kg) is taken for a
#: mass given in grams (a 3-D printer's effector is about 0.1 kg, the paper's
#: platform 0.18 kg; its pick-and-place payloads go up to 5 kg).
MAX_MASS = 20.0
#: The same for the mass of one rod (kg); the paper's rods are 0.08 kg.
MAX_ROD_MASS = 5.0

#: Names people give the robot's fields (other tools, papers, firmwares),
#: each with what lindelta calls it: an unknown [robot] key among these is
#: answered with this sentence instead of the nearest spelling (``m_rod``
#: is nearest to ``m_load``, the payload, which is not what it means).
KEY_HINTS = {
    "m_rod": "the mass of ONE rod is m_l (kg; each limb is a parallelogram of two rods)",
    "m_rods": "the mass of ONE rod is m_l (kg; each limb is a parallelogram of two rods)",
    "rod_mass": "the mass of ONE rod is m_l (kg; each limb is a parallelogram of two rods)",
    "m_arm": "the mass of ONE rod is m_l (kg; each limb is a parallelogram of two rods)",
    "m_effector": "the effector (platform) mass is m_p (kg); a payload it carries is m_load",
    "m_platform": "the effector (platform) mass is m_p (kg); a payload it carries is m_load",
    "effector_mass": "the effector (platform) mass is m_p (kg); a payload it carries is m_load",
    "m_carriage": "the mass of one carriage (slider) is m_s (kg)",
    "m_slider": "the mass of one carriage (slider) is m_s (kg)",
    "carriage_mass": "the mass of one carriage (slider) is m_s (kg)",
    "payload": "the payload carried by the platform is m_load (kg)",
    "m_payload": "the payload carried by the platform is m_load (kg)",
    "arm_length": "the rod length (joint centre to joint centre) is L (m)",
    "rod_length": "the rod length (joint centre to joint centre) is L (m)",
    "delta_radius": "Klipper's delta_radius is a - c - d in lindelta (a: base centre to rail "
                    "axis, c: carriage offset, d: effector offset; m)",
    "g": "gravity is a vector, gravity = [gx, gy, gz] (m/s^2; docs/conventions.md, section 2)",
}


def _finite(name: str, value) -> float:
    return real_number(f"RobotParams.{name}", value, key=name.split("[")[0])


def _stroke(name: str, value):
    """A stroke limit as given: None, one float (every rail) or a tuple of 3
    floats (rails 1, 2, 3 in tower order)."""
    if value is None:
        return None
    if isinstance(value, np.ndarray):
        value = value.tolist()
    if isinstance(value, (list, tuple)):
        if len(value) != 3:
            raise ParameterError(
                f"RobotParams.{name} must be one number (every rail) or a list of 3 (rails 1, 2, "
                f"3 in tower order), got {len(value)} values", keys=name)
        return tuple(_finite(f"{name}[{k}]", v) for k, v in enumerate(value))
    if isinstance(value, (str, bytes, bool)) or not np.isscalar(value):
        raise ParameterError(f"RobotParams.{name} must be None, a number or a list of 3 numbers "
                             f"(m), got {value!r}", keys=name)
    return _finite(name, value)


def _meta(unit: str, doc: str, shape: str) -> dict:
    """A field's unit, its one-line description (configuration tables) and
    its shape ("number", "vec3", or "stroke": a number or 3)."""
    return {"unit": unit, "doc": doc, "shape": shape}


@dataclass(frozen=True)
class RobotParams:
    """Geometry, masses and gravity of a linear delta robot.

    Parameters
    ----------
    a : float
        Distance from the base centre O to each rail axis, m.
    c : float
        Carriage offset, from the rail axis inwards to the rod joints, m.
    d : float
        Platform radius, from P to the platform's rod joints, m.
    L : float
        Rod length (joint centre to joint centre), m.
    tower_angles_deg : tuple of 3 float
        Rail angles theta_1..3 about Z, degrees.
    z_min, z_max : float
        Platform height limits of the workspace, m.
    m_p : float
        Platform mass, kg.
    m_s : float
        Slider (carriage) mass, kg.
    m_l : float
        Mass of ONE rod (each limb has two), kg.
    m_load : float
        Payload carried by the platform, kg.
    gravity : tuple of 3 float
        Gravity acceleration vector in the base frame, m/s^2.
    rod_radius : float
        Rod radius, m (used by the multibody plant; the analytic models treat
        the rods as slender).
    parallelogram_width : float
        Distance between the two rods of one limb, m (multibody plant only).
    q_min, q_max : float, tuple of 3 float, or None
        Rail stroke: the lowest and highest carriage position q_i along the
        rails, m (end stops or homing position): one number for the three
        rails, or three, for rails 1, 2, 3 in tower order
        (``tower_angles_deg``). None (default): no stop, the rails are as
        long as the workspace needs. Kept as given (a float stays a float);
        :attr:`q_min_rails` and :attr:`q_max_rails` give the three values.
    joint_incline_min_deg, joint_incline_max_deg : float
        Range of the universal joints' first axis (along t_i = e_z x e_i, the
        parallelogram's hinge): the rod's inclination from the rail in the
        radial plane of rail i, degrees, positive inwards (towards the robot's
        axis; asin(R / L) at the centre). Default -89.5 .. 89.5: no practical
        limit. Must lie in (-90, 90).
    joint_skew_max_deg : float
        Range of the second axis: |skew| of the parallelogram sideways (the
        rod's angle out of the radial plane), degrees, in (0, 90). Default 89.5.
        The platform's joints turn through the same two angles (the platform
        and the carriages only translate), so one range covers both ends.
    rail_radius : float
        Radius of the rails, m, for the clearance check: no rod may come
        closer than ``rail_radius + rod_radius`` to a rail's axis, no rail may
        pass between the two rods of a limb, and the platform (radius
        hypot(d, w / 2)) keeps ``rail_radius`` from every rail. Default 0.
        The rails are taken as infinite vertical lines (docs/workspace.md).
    """

    a: float = field(default=0.280, metadata=_meta(
        'm', 'distance from the base centre to each rail axis', 'number'))
    c: float = field(default=0.030, metadata=_meta(
        'm', 'carriage offset, from the rail axis inwards to the rod joints', 'number'))
    d: float = field(default=0.05351, metadata=_meta(
        'm', "platform radius, from P to the platform's rod joints", 'number'))
    L: float = field(default=0.365, metadata=_meta(
        'm', 'rod length, joint centre to joint centre', 'number'))
    tower_angles_deg: tuple = field(default=(210.0, 330.0, 90.0), metadata=_meta(
        'deg', 'rail angles theta_1..3 about Z', 'vec3'))
    z_min: float = field(default=0.3411, metadata=_meta(
        'm', 'lowest platform height of the workspace', 'number'))
    z_max: float = field(default=0.8521, metadata=_meta(
        'm', 'highest platform height of the workspace', 'number'))
    m_p: float = field(default=0.180, metadata=_meta(
        'kg', 'platform mass', 'number'))
    m_s: float = field(default=0.560, metadata=_meta(
        'kg', 'slider (carriage) mass', 'number'))
    m_l: float = field(default=0.080, metadata=_meta(
        'kg', 'mass of ONE rod (each limb has two)', 'number'))
    m_load: float = field(default=0.0, metadata=_meta(
        'kg', 'payload carried by the platform', 'number'))
    gravity: tuple = field(default=(0.0, -9.81, 0.0), metadata=_meta(
        'm/s^2', 'gravity vector in the base frame', 'vec3'))
    rod_radius: float = field(default=0.005, metadata=_meta(
        'm', 'rod radius (multibody plant)', 'number'))
    parallelogram_width: float = field(default=0.040, metadata=_meta(
        'm', 'distance between the two rods of a limb (multibody plant)', 'number'))
    q_min: float | tuple | None = field(default=None, metadata=_meta(
        'm', 'rail stroke: lowest carriage position, one value for every rail or 3 '
             '(rails 1, 2, 3 in tower order) (omitted: no stop)', 'stroke'))
    q_max: float | tuple | None = field(default=None, metadata=_meta(
        'm', 'rail stroke: highest carriage position, one value for every rail or 3 '
             '(rails 1, 2, 3 in tower order) (omitted: no stop)', 'stroke'))
    joint_incline_min_deg: float = field(default=-89.5, metadata=_meta(
        'deg', 'universal joints: lowest rod incline from the rail, positive inwards', 'number'))
    joint_incline_max_deg: float = field(default=89.5, metadata=_meta(
        'deg', 'universal joints: highest rod incline from the rail', 'number'))
    joint_skew_max_deg: float = field(default=89.5, metadata=_meta(
        'deg', 'universal joints: largest sideways skew of a limb', 'number'))
    rail_radius: float = field(default=0.0, metadata=_meta(
        'm', 'rail radius for the rod-rail clearance check', 'number'))
    _packed: np.ndarray = field(init=False, repr=False, compare=False)

    # ------------------------------------------------------------------ #
    def __post_init__(self):
        scal = {}
        for name in ("a", "c", "d", "L", "z_min", "z_max", "m_p", "m_s", "m_l",
                     "m_load", "rod_radius", "parallelogram_width",
                     "joint_incline_min_deg", "joint_incline_max_deg", "joint_skew_max_deg",
                     "rail_radius"):
            scal[name] = _finite(name, getattr(self, name))
            object.__setattr__(self, name, scal[name])
        for name in ("q_min", "q_max"):
            v = _stroke(name, getattr(self, name))
            object.__setattr__(self, name, v)
            if isinstance(v, tuple):
                scal.update({f"{name}[{k}]": x for k, x in enumerate(v)})
            elif v is not None:
                scal[name] = v
        for name in ("tower_angles_deg", "gravity"):
            raw = getattr(self, name)
            try:
                vals = tuple(raw)
            except TypeError:
                raise ParameterError(f"RobotParams.{name} must be a sequence of 3 numbers, got {raw!r}", keys=name) from None
            if len(vals) != 3:
                raise ParameterError(f"RobotParams.{name} must have 3 values, got {len(vals)}", keys=name)
            vals = tuple(_finite(f"{name}[{k}]", v) for k, v in enumerate(vals))
            object.__setattr__(self, name, vals)

        for name, v in scal.items():
            if abs(v) > 1e6:
                raise ParameterError(f"RobotParams.{name} = {v!r} is beyond 1e6 (m or kg); "
                                     f"lindelta works in SI units", keys=name.split("[")[0])
        gnorm = math.sqrt(sum(v * v for v in self.gravity))
        if gnorm > 1e3:
            raise ParameterError(f"RobotParams.gravity has magnitude {gnorm:.4g} m/s^2; allowed "
                                 f"up to 1e3 m/s^2 (about 100 g)", keys="gravity")
        for name in ("m_p", "m_s", "m_load", "m_l"):
            top = MAX_ROD_MASS if name == "m_l" else MAX_MASS
            if scal[name] > top:
                raise ParameterError(
                    f"RobotParams.{name} = {scal[name]!r} kg: more than {top:g} kg looks like a "
                    f"mass given in grams (a {scal[name]:g} g part is {scal[name] / 1000:g} kg); "
                    f"lindelta uses SI units (kg)", keys=name)
        for name in ("a", "L", "m_p", "m_s"):
            if scal[name] <= 0:
                raise ParameterError(f"RobotParams.{name} must be > 0, got {scal[name]!r}", keys=name)
        if self.L > MAX_ROD_LENGTH:
            raise ParameterError(
                f"RobotParams.L = {self.L!r} m: rods longer than {MAX_ROD_LENGTH:g} m look like a "
                f"robot given in millimetres; lindelta uses SI units (m, kg, s)", keys="L")
        for name in ("c", "d", "m_l", "m_load", "rod_radius", "parallelogram_width",
                     "rail_radius"):
            if scal[name] < 0:
                raise ParameterError(f"RobotParams.{name} must be >= 0, got {scal[name]!r}", keys=name)
        if self.a <= self.d + self.rail_radius:
            raise ParameterError(
                f"RobotParams: the rails (a = {self.a} m, rail_radius = {self.rail_radius} m) "
                f"sit inside the platform (d = {self.d} m): a must exceed d + rail_radius; "
                f"check the values (lindelta uses SI units, m)", keys=("a", "d", "rail_radius"))
        R = self.a - self.c - self.d
        if R <= 0:
            raise ParameterError(
                f"RobotParams: a - c - d must be > 0 (rail radius beyond carriage offset plus "
                f"platform radius), got a={self.a}, c={self.c}, d={self.d} -> {R:.6g}",
                keys=("a", "c", "d"))
        if self.L <= R * 1.0001:
            raise ParameterError(
                f"RobotParams.L = {self.L} is too short to reach the platform: it must exceed "
                f"a - c - d = {R:.6g} m (the horizontal distance from a carriage to the platform "
                f"at the centre)", keys=("L", "a", "c", "d"))
        if not 0 <= self.z_min < self.z_max:
            raise ParameterError(
                f"RobotParams: need 0 <= z_min < z_max, got z_min={self.z_min}, z_max={self.z_max}",
                keys=("z_min", "z_max"))
        th = [math.radians(t) for t in self.tower_angles_deg]
        for i in range(3):
            for j in range(i + 1, 3):
                sep = abs(math.remainder(th[i] - th[j], 2 * math.pi))
                if sep < math.radians(1.0):
                    raise ParameterError(
                        f"RobotParams.tower_angles_deg: towers {i + 1} and {j + 1} coincide "
                        f"({self.tower_angles_deg[i]} and {self.tower_angles_deg[j]} deg); "
                        f"they must be at least 1 deg apart", keys="tower_angles_deg")
        if self.rod_radius >= 0.25 * self.L:
            raise ParameterError(
                f"RobotParams.rod_radius = {self.rod_radius} m is not slender: it must be < L/4",
                keys=("rod_radius", "L"))
        self._check_limits()
        e = [(math.cos(t), math.sin(t)) for t in th]
        packed = np.array(
            [R, self.L, e[0][0], e[0][1], e[1][0], e[1][1], e[2][0], e[2][1],
             self.z_min, self.z_max, self.m_p, self.m_s, self.m_l, self.m_load,
             *self.gravity, *self.q_min_rails, *self.q_max_rails,
             math.radians(self.joint_incline_min_deg),
             math.radians(self.joint_incline_max_deg), math.radians(self.joint_skew_max_deg),
             self.a, self.c, self.d, self.parallelogram_width, self.rod_radius,
             self.rail_radius], dtype=np.float64)
        packed.setflags(write=False)
        object.__setattr__(self, "_packed", packed)

    @staticmethod
    def key_hint(key: str) -> str | None:
        """What lindelta calls a robot field known under another name
        (:data:`KEY_HINTS`, e.g. ``m_rod``), as a sentence; None otherwise."""
        return KEY_HINTS.get(str(key).strip().lower())

    def _check_limits(self) -> None:
        """The physical limits: stroke, joint ranges, rail clearance at the carriage."""
        lo, hi = self.q_min_rails, self.q_max_rails
        for name, vals in (("q_min", lo), ("q_max", hi), ("z_min", (self.z_min,)),
                           ("z_max", (self.z_max,))):
            for v in vals:
                if math.isfinite(v) and abs(v) > MAX_POSITION:
                    raise ParameterError(
                        f"RobotParams.{name} = {v!r} m: a carriage stop or workspace height "
                        f"beyond {MAX_POSITION:g} m looks like a robot given in millimetres; "
                        f"lindelta uses SI units (m, kg, s)", keys=name)
        if not isinstance(self.q_min, tuple) and not isinstance(self.q_max, tuple):
            if not lo[0] < hi[0]:
                raise ParameterError(
                    f"RobotParams: need q_min < q_max (rail stroke), got q_min={self.q_min}, "
                    f"q_max={self.q_max}", keys=("q_min", "q_max"))
        for i in range(3):
            if not lo[i] < hi[i]:
                a = f"q_min[{i}]" if isinstance(self.q_min, tuple) else "q_min"
                b = f"q_max[{i}]" if isinstance(self.q_max, tuple) else "q_max"
                raise ParameterError(
                    f"RobotParams: need q_min < q_max on every rail (rail stroke), got "
                    f"{a} = {lo[i]} >= {b} = {hi[i]} on rail {i + 1} (the lists give rails "
                    f"1, 2, 3 in tower order)", keys=("q_min", "q_max"))
        lo, hi = self.joint_incline_min_deg, self.joint_incline_max_deg
        if not -90.0 < lo < hi < 90.0:
            raise ParameterError(
                f"RobotParams: the universal-joint incline range must satisfy -90 < "
                f"joint_incline_min_deg < joint_incline_max_deg < 90 (degrees), got {lo} .. {hi}",
                keys=("joint_incline_min_deg", "joint_incline_max_deg"))
        if not 0.0 < self.joint_skew_max_deg < 90.0:
            raise ParameterError(
                f"RobotParams.joint_skew_max_deg must be in (0, 90) degrees, got "
                f"{self.joint_skew_max_deg!r}", keys="joint_skew_max_deg")
        if self.rail_radius > 0:
            start = math.hypot(self.c, 0.5 * self.parallelogram_width)
            if start < self.rail_radius + self.rod_radius:
                raise ParameterError(
                    f"RobotParams: the rods start {start:.4g} m from their rail's axis "
                    f"(hypot(c, parallelogram_width / 2)), inside rail_radius + rod_radius = "
                    f"{self.rail_radius + self.rod_radius:.4g} m",
                    keys=("rail_radius", "c", "parallelogram_width", "rod_radius"))

    # ------------------------------------------------------------------ #
    @classmethod
    def paper(cls) -> "RobotParams":
        """Table I of the paper, with gravity (0, -9.81, 0) (docs/conventions.md)."""
        return cls()

    def replace(self, **changes) -> "RobotParams":
        """A copy with some fields changed (validated again)."""
        names = {f.name for f in dataclasses.fields(self) if f.init}
        bad = sorted(set(changes) - names)
        if bad:
            raise ParameterError(f"RobotParams has no field {bad[0]!r}; fields are {sorted(names)}",
                                 keys=bad[0])
        return dataclasses.replace(self, **changes)

    def to_dict(self) -> dict:
        """Plain dict of the init fields (JSON/TOML friendly: a stroke limit
        that is not given, None, is left out)."""
        out = {}
        for f in dataclasses.fields(self):
            if f.init:
                v = getattr(self, f.name)
                if v is None:
                    continue
                out[f.name] = list(v) if isinstance(v, tuple) else v
        return out

    @classmethod
    def field_names(cls) -> tuple:
        return tuple(f.name for f in dataclasses.fields(cls) if f.init)

    @classmethod
    def field_info(cls) -> dict:
        """name -> {"unit", "doc", "shape", "default"} of every field: the one
        place the configuration's [robot] table takes them from."""
        return {f.name: {**f.metadata, "default": f.default}
                for f in dataclasses.fields(cls) if f.init}

    # ------------------------------------------------------------------ #
    @property
    def q_min_rails(self) -> tuple:
        """The lowest carriage position of rails 1, 2, 3, m (3 floats; -inf
        where no stop is given)."""
        v = self.q_min
        return (-math.inf,) * 3 if v is None else v if isinstance(v, tuple) else (v,) * 3

    @property
    def q_max_rails(self) -> tuple:
        """The highest carriage position of rails 1, 2, 3, m (3 floats; +inf
        where no stop is given)."""
        v = self.q_max
        return (math.inf,) * 3 if v is None else v if isinstance(v, tuple) else (v,) * 3

    @property
    def R(self) -> float:
        """a - c - d, m."""
        return self.a - self.c - self.d

    @property
    def e(self) -> np.ndarray:
        """Rail directions e_i in the XY plane, shape (3, 3) (rows)."""
        th = np.radians(self.tower_angles_deg)
        return np.stack([np.cos(th), np.sin(th), np.zeros(3)], axis=1)

    @property
    def g(self) -> np.ndarray:
        """Gravity vector, shape (3,), m/s^2."""
        return np.array(self.gravity, dtype=float)

    @property
    def packed(self) -> np.ndarray:
        """Read-only float64 vector of the first :data:`N_DYNAMICS` fields of
        ``PACK_FIELDS`` (geometry, masses, gravity): what the kinematics and
        dynamics kernels read (17 values; plants and controllers copy it into
        fixed-size parameter vectors)."""
        return self._packed[:N_DYNAMICS]

    @property
    def packed_workspace(self) -> np.ndarray:
        """Read-only float64 vector of all of ``PACK_FIELDS``: :attr:`packed`
        followed by the physical limits, for the workspace kernels
        (:func:`lindelta._kernels.check_one`, ``check_path``)."""
        return self._packed
