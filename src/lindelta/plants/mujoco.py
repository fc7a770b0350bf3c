"""Full multibody plant in MuJoCo, generated from :class:`~lindelta.params.RobotParams`.

The model (``docs/mujoco.md``) is the counterpart of the paper's Simscape
model: 21 degrees of freedom, 18 constraint rows.

* Three sliders on slide joints along Z at ``A_i = a e_i``; ``ref`` is set so
  that ``qpos`` is the absolute slider position ``q_i`` of docs/conventions.md.
* Each limb a parallelogram of TWO rods (uniform solid cylinders of mass
  ``m_l``, radius ``rod_radius``), ``parallelogram_width`` apart along
  ``t_i = e_z x e_i``. Each rod hangs from its carriage at
  ``C_i +- (w/2) t_i`` on a universal joint (hinge about ``t_i``, then a
  hinge about the rotated second axis) and is closed on the platform by an
  equality ``connect`` between the rod-end site and the platform site at
  ``D_i +- (w/2) t_i``.
* The platform a free body of mass ``m_p + m_load`` with the inertia of a
  disc with thickness. Its orientation is held only by the parallelograms,
  so its tilt is a genuine physics diagnostic.
* Force actuators (``motor``, gear 1) on the sliders; gravity from the robot;
  contacts disabled (the model has no contact geometry on purpose).

Frame, tower order and signs are those of docs/conventions.md (:mod:`lindelta.params`).
"""

from __future__ import annotations

import math
import os
import signal

import numpy as np

from .. import _kernels as K
from .. import status as S
from .._ffi import call_void2, carray, f8_ptr
from .._jit import kernel
from .._util import Layout
from ..errors import LindeltaError, ParameterError, WorkspaceError
from ..params import RobotParams
from ..schema import Field, Invalid, Schema, array, choice, optional, real
from .base import COMMON, READ_SIG, STEP_SIG, Plant, check_reset_state

# MuJoCo's import starts a short-lived Python subprocess (GLFW's library
# probe), which a terminal's Ctrl-C, sent to the whole process group, would
# make print a traceback of its own. So SIGINT is blocked while MuJoCo
# imports (a blocked signal stays blocked in the children started meanwhile)
# and unblocked afterwards, when a Ctrl-C that came in the meantime is
# delivered here, as a KeyboardInterrupt of this import: the command line's
# one line "lindelta: interrupted", exit status 130.
_MASK = hasattr(signal, "pthread_sigmask")
_OLD_MASK = signal.pthread_sigmask(signal.SIG_BLOCK, {signal.SIGINT}) if _MASK else None
try:
    from .mjcf import (DEFAULT_SOLIMP, _hinge_angles, _rod_rest_frames,  # noqa: F401
                       build_mjcf, build_spec, export_mjcf, spec_xml)
    from .mjcf import slider_ranges  # noqa: F401  (public: the joint ranges of the model)

    try:  # MuJoCo is a hard dependency, but keep the import error readable
        import mujoco
    except ImportError as exc:  # pragma: no cover
        raise LindeltaError(f"the MuJoCo plant needs the 'mujoco' package: {exc}") from exc
finally:
    if _MASK:
        signal.pthread_sigmask(signal.SIG_SETMASK, _OLD_MASK)  # a pending Ctrl-C lands here


_C_ADDR = None


def _c_addresses():
    """Addresses of mj_step and mj_kinematics in the MuJoCo library that the
    Python bindings themselves load (found on first use, then kept)."""
    global _C_ADDR
    if _C_ADDR is not None:
        return _C_ADDR
    import ctypes
    import glob

    here = os.path.dirname(mujoco.__file__)
    libs = (glob.glob(os.path.join(here, f"libmujoco.so.{mujoco.__version__}"))
            + sorted(glob.glob(os.path.join(here, "libmujoco.so*"))
                     + glob.glob(os.path.join(here, "libmujoco*.dylib"))
                     + glob.glob(os.path.join(here, "mujoco*.dll"))))
    for path in libs:
        try:
            lib = ctypes.CDLL(path)
        except OSError:
            continue
        _C_ADDR = tuple(ctypes.cast(getattr(lib, n), ctypes.c_void_p).value
                        for n in ("mj_step", "mj_kinematics"))
        return _C_ADDR
    raise LindeltaError("the MuJoCo plant cannot find the MuJoCo C library (libmujoco) beside "
                        "the mujoco Python package; reinstall mujoco")


_WARNINGS_ROUTED = False


def _route_mujoco_warnings():
    """Send MuJoCo's warnings to the "lindelta.mujoco" logger instead of a
    MUJOCO_LOG.TXT file in the working directory, unless the user installed a
    handler of their own. Done when the first plant is built, not at import."""
    global _WARNINGS_ROUTED
    import logging

    if not _WARNINGS_ROUTED and mujoco.get_mju_user_warning() is None:
        log = logging.getLogger("lindelta.mujoco")
        mujoco.set_mju_user_warning(lambda msg: log.warning("MuJoCo: %s", msg))
        if not log.hasHandlers():  # a library does not print: the run's message names the
            log.addHandler(logging.NullHandler())  # warning; logging config shows them
    _WARNINGS_ROUTED = True


#: MuJoCo's own bound on a control value (mjMAXVAL); beyond it mj_step warns
#: "huge value in CTRL" and ignores the force
_MJ_MAXVAL = 1e10
#: Smallest body mass the plant accepts, kg: MuJoCo refuses moving bodies
#: whose mass is at or below mjMINVAL (1e-15) and is ill-conditioned long
#: before; the rigid-rod plant takes massless rods.
MIN_BODY_MASS = 1e-6

__all__ = ["MujocoPlant", "build_mjcf", "export_mjcf",
           "DEFAULT_SOLIMP", "DEFAULT_RESIDUAL_LIMIT", "DEFAULT_TILT_LIMIT"]

#: Default bound on the largest rod-end gap, m. Measured on the paper's CTC and
#: PID runs: a few 1e-8 m (docs/mujoco.md); 1e-5 m is far above that and still
#: 100x below the millimetre tracking errors under study.
DEFAULT_RESIDUAL_LIMIT = 1e-5
#: Default bound on the platform's rotation away from its assembled
#: orientation, rad. Ideal parallelograms keep it at numerical-noise level
#: (measured < 1e-6 rad); 1e-3 rad flags a mechanism that has come apart.
DEFAULT_TILT_LIMIT = 1e-3


# --------------------------------------------------------------------------- #
# the plant
#
#: the plant's packed integers: the addresses of the model, the data, mj_step,
#: mj_kinematics, qpos, qvel, ctrl and site_xpos, then nq, nv, nsite, the slide
#: joints' qpos and dof addresses, the platform's qpos address, the rod-end
#: site pairs, the number of limited hinges; after them the hinges' qpos
#: addresses (nlim) and the address of qfrc_applied
PI = Layout(model=1, data=1, mj_step=1, mj_kinematics=1, qpos=1, qvel=1, ctrl=1, site_xpos=1,
            nq=1, nv=1, nsite=1, qa=3, va=3, pq=1, s1=6, s2=6, nlim=1)
(_PI_M, _PI_D, _PI_STEP, _PI_KIN, _PI_QPOS, _PI_QVEL, _PI_CTRL, _PI_SITE, _PI_NQ, _PI_NV,
 _PI_NSITE, _PI_QA, _PI_VA, _PI_PQ, _PI_S1, _PI_S2, _PI_NLIM, _PI_LIM) = PI.bounds
#: the plant's packed floats: the residual, tilt and control limits; after them the
#: limited hinges' (low, high) pairs (2 nlim)
PF = Layout(residual_limit=1, tilt_limit=1, ctrl_limit=1)
_PF_GAP, _PF_TILT, _PF_CTRL, _PF_LIM = PF.bounds


@kernel(signature=READ_SIG)
def mujoco_read(pf, pi, q, qd, p, diag, info):
    qpos = carray(f8_ptr(pi[_PI_QPOS]), pi[_PI_NQ])
    qvel = carray(f8_ptr(pi[_PI_QVEL]), pi[_PI_NV])
    sx = carray(f8_ptr(pi[_PI_SITE]), 3 * pi[_PI_NSITE])
    pq = pi[_PI_PQ]
    for i in range(3):
        q[i] = qpos[pi[_PI_QA + i]]
        qd[i] = qvel[pi[_PI_VA + i]]
        p[i] = qpos[pq + i]
    call_void2(pi[_PI_KIN], pi[_PI_M], pi[_PI_D])  # mj_kinematics: site positions of this qpos
    best = 0.0
    for k in range(6):
        a = 3 * pi[_PI_S1 + k]
        b = 3 * pi[_PI_S2 + k]
        dx = sx[a] - sx[b]
        dy = sx[a + 1] - sx[b + 1]
        dz = sx[a + 2] - sx[b + 2]
        v = dx * dx + dy * dy + dz * dz
        if not v <= best:  # also propagates NaN
            best = v
    gap = np.sqrt(best)
    w = abs(qpos[pq + 3])
    if w > 1.0:
        w = 1.0
    tilt = 2.0 * np.arccos(w)
    diag[0] = gap
    diag[1] = tilt
    if not (np.isfinite(gap) and np.isfinite(tilt)):
        return S.DIVERGED
    for i in range(3):
        if not (np.isfinite(q[i]) and np.isfinite(qd[i]) and np.isfinite(p[i])):
            return S.DIVERGED
    if gap > pf[_PF_GAP]:
        info[0] = gap
        info[1] = pf[_PF_GAP]
        return S.CONSTRAINT_GAP
    if tilt > pf[_PF_TILT]:
        info[0] = tilt
        info[1] = pf[_PF_TILT]
        return S.TILT
    nlim = pi[_PI_NLIM]
    for j in range(nlim):
        x = qpos[pi[_PI_LIM + j]]
        if x < pf[_PF_LIM + 2 * j] or x > pf[_PF_LIM + 1 + 2 * j]:
            info[0] = j
            info[1] = x
            return S.JOINT_LIMIT
    return S.OK


@kernel(signature=STEP_SIG)
def mujoco_step(pf, pi, f, fe, n, f_applied, info):
    ctrl = carray(f8_ptr(pi[_PI_CTRL]), 3)
    qfrc = carray(f8_ptr(pi[_PI_LIM + pi[_PI_NLIM]]), pi[_PI_NV])
    lim = pf[_PF_CTRL]
    for i in range(3):
        if not abs(fe[i]) <= _MJ_MAXVAL:
            return S.BAD_CTRL
        qfrc[pi[_PI_VA + i]] = fe[i]  # on the slide joint: not an actuator, never clipped
        x = f[i]
        if not abs(x) <= _MJ_MAXVAL:  # MuJoCo would refuse it and warn
            return S.BAD_CTRL
        if x > lim:
            x = lim
        elif x < -lim:
            x = -lim
        f_applied[i] = x
        ctrl[i] = x
    for _ in range(n):
        call_void2(pi[_PI_STEP], pi[_PI_M], pi[_PI_D])
    return S.OK


def _geometry_errors(v):
    """The 18 geometric errors as a plain dict (groups of 3, m and rad)."""
    from ..geometry import GROUPS, GeometryErrors

    if isinstance(v, GeometryErrors):
        return v.to_dict()
    if not isinstance(v, dict):
        raise Invalid(f"must be a table of geometric errors ({', '.join(GROUPS)}: 3 numbers "
                      f"each, m or rad), got {type(v).__name__}")
    try:
        return GeometryErrors.from_dict(v, source="geometry_errors").to_dict()
    except ParameterError as exc:
        raise Invalid(str(exc).replace("geometry_errors: ", "")) from None


_geometry_errors.kind = "table of geometric errors (lindelta.geometry.GeometryErrors fields)"


def _solimp(v):
    vals = array(5)(v)
    d0, d1, width, mid, power = vals
    if not (0 < d0 < 1 and 0 < d1 < 1):
        raise Invalid(f"dmin and dmax (elements 0, 1) must be in (0, 1), got {vals.tolist()}")
    if not (width > 0 and 0 < mid < 1 and power >= 1):
        raise Invalid(f"needs width > 0, midpoint in (0, 1) and power >= 1 (elements 2-4), got "
                      f"{vals.tolist()}")
    return [float(x) for x in vals]


_solimp.kind = "list of 5 numbers (dmin, dmax in (0, 1), width > 0, midpoint in (0, 1), power >= 1)"


def _solref(v):
    vals = array(2, positive=True)(v)
    return [float(x) for x in vals]


_solref.kind = "list of 2 numbers > 0 (time constant s, damping ratio)"


class MujocoPlant(Plant):
    """The robot as a MuJoCo multibody system (21 DOF, 18 constraint rows),
    generated from its RobotParams (``docs/mujoco.md``).

    Each sample logs the largest rod-end gap and the platform tilt; a run
    stops, incomplete, when either exceeds its bound, when a joint reaches
    its range (the robot is then no longer the modelled one), or when MuJoCo
    reports an unstable simulation.
    """

    name = "mujoco"
    label = "MuJoCo multibody"
    summary_text = "MuJoCo multibody model: two rods per limb, universal joints, loop closures"
    read = mujoco_read
    step_fn = mujoco_step
    diagnostics = ("constraint_residual_m", "platform_tilt_rad")
    max_physics_dt = 0.01
    chunk_ticks = 250
    schema = COMMON | Schema(
        residual_limit=Field(real(positive=True), DEFAULT_RESIDUAL_LIMIT, "m",
                             "largest allowed rod-end gap before the run stops"),
        tilt_limit=Field(real(positive=True), DEFAULT_TILT_LIMIT, "rad",
                         "largest allowed platform tilt before the run stops"),
        rod_radius=Field(optional(real(nonneg=True)), None, "m",
                         "overrides robot.rod_radius (e.g. 1e-4 for slender rods)"),
        integrator=Field(choice("RK4", "Euler", "implicit", "implicitfast"), "RK4", "",
                         "MuJoCo integrator"),
        solref=Field(optional(_solref), None, "s, -",
                     "equality-constraint reference; default (2 physics_dt, 1)"),
        solimp=Field(_solimp, list(DEFAULT_SOLIMP), "", "equality-constraint impedance"),
        ctrlrange=Field(optional(real(positive=True, hi=1e10)), None, "N",
                        "the engine's own actuator limit (forces are clipped to +-ctrlrange)"),
        xy_radius=Field(optional(real(positive=True)), None, "m",
                        "radius of the XY disc the joint ranges are sized for (default: the "
                        "disc where cond(J) <= 10)"),
        slider_margin=Field(real(nonneg=True, hi=1.0), 0.01, "m",
                            "margin of the slider ranges beyond the workspace"),
        hinge_margin_deg=Field(real(nonneg=True, hi=45.0), 3.0, "deg",
                               "margin of the universal-joint ranges beyond the workspace"),
        platform_thickness=Field(optional(real(lo=1e-5, hi=1.0)), None, "m",
                                 "thickness of the platform disc (default a fifth of its radius)"),
        geometry_errors=Field(optional(_geometry_errors), None, "m, rad",
                              "the robot as built: the 18 errors of docs/calibration.md "
                              "(dtheta, da, dq0, tilt_r, tilt_t, dL, 3 each) that the "
                              "controller's model does not know"),
    )

    @classmethod
    def validate(cls, robot: RobotParams, options: dict) -> None:
        """The checks that need no engine (run by the config loader)."""
        for name, m in (("m_l", robot.m_l), ("m_s", robot.m_s),
                        ("m_p", robot.m_p + robot.m_load)):
            if not m >= MIN_BODY_MASS:
                key = name
                raise ParameterError(
                    f"the MuJoCo plant needs every body heavier than {MIN_BODY_MASS:g} kg "
                    f"(MuJoCo refuses lighter moving bodies); robot.{key} gives {m:g} kg: use "
                    f"at least {MIN_BODY_MASS:g} kg, or plant type = 'rigid-rod', which takes "
                    f"massless rods", keys=key)
        if not robot.parallelogram_width > 0:
            raise ParameterError(
                "RobotParams.parallelogram_width must be > 0 for the multibody plant: with the "
                "two rods of a limb coincident nothing holds the platform's orientation",
                keys="parallelogram_width")
        rr = options.get("rod_radius")
        if rr is not None and not rr < 0.25 * robot.L:
            raise ParameterError(f"rod_radius = {rr} m is not slender: it must be < L/4 = "
                                 f"{0.25 * robot.L:g} m", keys="rod_radius",
                                 reason=f"must be < L/4 = {0.25 * robot.L:g} m, got {rr}")
        xy = options.get("xy_radius")
        if xy is not None:  # the joint ranges of that disc must exist (else: refused at build)
            try:
                slider_ranges(robot, xy, options.get("slider_margin", 0.01),
                              options.get("hinge_margin_deg", 3.0))
            except LindeltaError as exc:
                raise ParameterError(f"xy_radius = {xy:g} m: {exc}", keys="xy_radius",
                                     reason=f"the joint ranges cannot be sized for this disc: "
                                            f"{exc}") from None

    def _build(self):
        o = self.options
        self.validate(self.robot, o)
        _route_mujoco_warnings()
        step_addr, kin_addr = _c_addresses()
        robot = self.robot if o["rod_radius"] is None else self.robot.replace(
            rod_radius=o["rod_radius"])
        self.robot = robot
        self.residual_limit = float(o["residual_limit"])
        self.tilt_limit = float(o["tilt_limit"])
        mjcf = {k: o[k] for k in ("integrator", "solref", "solimp", "ctrlrange", "xy_radius",
                                  "slider_margin", "hinge_margin_deg", "platform_thickness")}
        self._mjcf_options = {k: v for k, v in mjcf.items() if v is not None}
        from ..geometry import GeometryErrors

        errors = GeometryErrors.from_dict(o["geometry_errors"] or {})
        spec, info = build_spec(robot, timestep=self.physics_dt, viscous=self.viscous,
                                coulomb=self.coulomb, geometry_errors=errors,
                                **self._mjcf_options)
        self.xml = spec_xml(spec, robot)
        #: the error model of the robot as built (None: the nominal robot)
        self.geometry = None if errors.is_zero() else info["geometry"]
        try:
            self.model = m = mujoco.MjModel.from_xml_string(self.xml)
        except ValueError as exc:
            why = " ".join(str(exc).replace("\\n", "\n").split())  # one line, MuJoCo's words
            why = why[len("Error: "):] if why.startswith("Error: ") else why
            raise ParameterError(f"MuJoCo cannot build this robot: {why}") from None
        self.data = d = mujoco.MjData(m)

        jid = lambda n: mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_JOINT, n)  # noqa: E731
        self._qa = np.array([m.jnt_qposadr[jid(f"slide{i + 1}")] for i in range(3)])
        self._va = np.array([m.jnt_dofadr[jid(f"slide{i + 1}")] for i in range(3)])
        hinges = [f"rod{i + 1}{ab}_u{h}" for i in range(3) for ab in "ab" for h in (1, 2)]
        self._hq = np.array([m.jnt_qposadr[jid(n)] for n in hinges]).reshape(6, 2)
        self._hv = np.array([m.jnt_dofadr[jid(n)] for n in hinges]).reshape(6, 2)
        fj = jid("platform_free")
        self._pq = int(m.jnt_qposadr[fj])
        self._pv = int(m.jnt_dofadr[fj])
        sid = lambda n: mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_SITE, n)  # noqa: E731
        tags = [f"{i + 1}{ab}" for i in range(3) for ab in "ab"]
        s1 = [sid(f"rod{t}_end") for t in tags]
        s2 = [sid(f"plat{t}") for t in tags]
        # (3, 2): each slider's range, rails in tower order
        self.q_range = np.array([m.jnt_range[jid(f"slide{i + 1}")] for i in range(3)])
        # limited joints: the sliders, then the hinges (status.JOINT_LIMIT names them)
        lim_names = [f"slide{i + 1}" for i in range(3)] + hinges
        lim = [(int(m.jnt_qposadr[jid(n)]), *m.jnt_range[jid(n)]) for n in lim_names]
        self._lim_names = lim_names
        p0 = np.array([0.0, 0.0, 0.5 * (robot.z_min + robot.z_max)])
        q0, _ = K.ik(robot.packed, p0)
        self._R0 = _rod_rest_frames(robot, p0, q0) if self.geometry is None else info["R0"]
        self._e = robot.e
        self._solref = tuple(float(v) for v in m.eq_solref[0])
        self._solimp = tuple(float(v) for v in m.eq_solimp[0])
        ctrl_lim = float(o["ctrlrange"]) if o["ctrlrange"] is not None else np.inf
        self.actuator_limit = ctrl_lim  # the loop saturates to it as well (simulation.py)
        self.pf = np.array([self.residual_limit, self.tilt_limit, ctrl_lim]
                           + [x for _, lo, hi in lim for x in (lo, hi)], dtype=float)
        self.pi = np.array([m._address, d._address, step_addr, kin_addr,
                            d.qpos.ctypes.data, d.qvel.ctypes.data, d.ctrl.ctypes.data,
                            d.site_xpos.ctypes.data, m.nq, m.nv, m.nsite,
                            *self._qa, *self._va, self._pq, *s1, *s2, len(lim),
                            *[a for a, _, _ in lim], d.qfrc_applied.ctypes.data],
                           dtype=np.int64)
        self._warn = [d.warning[int(mujoco.mjtWarning.mjWARN_BADQACC)],
                      d.warning[int(mujoco.mjtWarning.mjWARN_BADCTRL)]]
        self._warn0 = [w.number for w in self._warn]
        self.reset(q0, np.zeros(3))

    def reset(self, q, qd):
        """Assemble the mechanism at slider state (q, qd) (m, m/s): platform at
        forward kinematics of q with velocity J^-1 qd, rods along D_i - C_i
        with the hinge rates that keep the rod ends on the platform."""
        q, qd = check_reset_state(q, qd)
        for i, (lo, hi) in enumerate(self.q_range):
            if not lo <= q[i] <= hi:
                raise WorkspaceError(
                    f"q = {q.tolist()} leaves the model's slider range of rail {i + 1}, "
                    f"[{lo:.4g}, {hi:.4g}] m (the rail stroke, or where none is given the "
                    f"workspace z in [{self.robot.z_min}, {self.robot.z_max}] m plus margin)")
        if self.geometry is None:
            rp = self.robot.packed
            p, st = K.fk(rp, q)
            if st != K.OK:
                raise WorkspaceError(f"q = {q.tolist()} has no forward-kinematics solution")
            J, st = K.jac(rp, p, q)
            if st != K.OK:
                raise WorkspaceError(f"q = {q.tolist()} is singular")
            pd = np.linalg.solve(J, qd)
            rods = [(p - self.robot.R * self._e[i] - q[i] * np.array([0.0, 0.0, 1.0]),
                     np.array([0.0, 0.0, 1.0]), self.robot.L) for i in range(3)]
        else:
            # the robot as built: rod i runs from S_i = b_i + (q_i + dq0_i) u_i
            # to the platform, |P - S_i| = L_i, so n_i . pd = (n_i . u_i) qd_i
            g = self.geometry
            p = g.forward(q)
            S = g.centres(q[None])[0]
            n = (p[None] - S) / g.L[:, None]
            A = n / np.linalg.norm(n, axis=1)[:, None]
            if abs(np.linalg.det(A)) < 1e-9:
                raise WorkspaceError(f"q = {q.tolist()} is singular for the robot as built")
            pd = np.linalg.solve(A, np.einsum("ij,ij->i", A, g.u) * qd)
            rods = [(p - S[i], g.u[i], g.L[i]) for i in range(3)]
        m, d = self.model, self.data
        mujoco.mj_resetData(m, d)
        qpos = d.qpos
        qvel = d.qvel
        qpos[self._qa] = q
        qvel[self._va] = qd
        qpos[self._pq:self._pq + 3] = p
        qpos[self._pq + 3:self._pq + 7] = (1.0, 0.0, 0.0, 0.0)
        qvel[self._pv:self._pv + 3] = pd
        qvel[self._pv + 3:self._pv + 6] = 0.0
        for i in range(3):
            rod, rail, length = rods[i]
            l = rod / length
            ld = (pd - qd[i] * rail) / length
            th1, th2, v = _hinge_angles(self._R0[i], l)
            vd = self._R0[i].T @ ld
            th2d = vd[0] / math.cos(th2)
            th1d = (-v[2] * vd[1] + v[1] * vd[2]) / (v[1] ** 2 + v[2] ** 2)
            for k in (2 * i, 2 * i + 1):
                qpos[self._hq[k]] = (th1, th2)
                qvel[self._hv[k]] = (th1d, th2d)
        mujoco.mj_forward(m, d)
        self._warn0 = [w.number for w in self._warn]

    def check_chunk(self, t0, t1):
        now = [w.number for w in self._warn]
        if now != self._warn0:
            self._warn0 = now
            return "MuJoCo warning: " + ("bad acceleration" if now[0] else "bad control")
        return None

    def summary(self, extra=None):
        extra = extra or {}
        gap = np.asarray(extra.get("constraint_residual_m", []))
        tilt = np.asarray(extra.get("platform_tilt_rad", []))
        return {"max_constraint_residual_m": float(np.nanmax(gap)) if gap.size else 0.0,
                "max_platform_tilt_rad": float(np.nanmax(tilt)) if tilt.size else 0.0,
                "residual_limit_m": self.residual_limit, "tilt_limit_rad": self.tilt_limit,
                "physics_steps": None}

    def settings(self):
        m = self.model
        integ = {int(mujoco.mjtIntegrator.mjINT_RK4): "RK4",
                 int(mujoco.mjtIntegrator.mjINT_EULER): "Euler",
                 int(mujoco.mjtIntegrator.mjINT_IMPLICIT): "implicit",
                 int(mujoco.mjtIntegrator.mjINT_IMPLICITFAST): "implicitfast"}[int(m.opt.integrator)]
        return {"name": self.name, "engine": "mujoco", "mujoco_version": mujoco.__version__,
                "integrator": integ, "physics_dt": self.physics_dt,
                "equality_solref": list(self._solref), "equality_solimp": list(self._solimp),
                "viscous_n_s_per_m": self.viscous.tolist(), "coulomb_n": self.coulomb.tolist(),
                "residual_limit_m": self.residual_limit, "tilt_limit_rad": self.tilt_limit,
                "slider_range_m": self.q_range.tolist(),
                "geometry_errors": None if self.geometry is None else
                self.geometry.errors.to_dict(),
                "nq": int(m.nq), "nv": int(m.nv), "n_equality_rows": 3 * int(m.neq),
                "mjcf_options": {k: (list(v) if isinstance(v, tuple) else v)
                                 for k, v in self._mjcf_options.items()},
                "robot": self.robot.to_dict()}

    # helpers used by tests and the viewer ----------------------------------
    def slider_accel(self, f):
        """Slider accelerations (3,) m/s^2 at the current state under forces f
        (one mj_forward; the state is not advanced)."""
        self.data.ctrl[:] = f
        mujoco.mj_forward(self.model, self.data)
        return self.data.qacc[self._va].copy()

    def energy(self):
        """Kinetic + gravitational potential energy (J) of the current state,
        as MuJoCo computes it (mj_energyPos / mj_energyVel)."""
        m, d = self.model, self.data
        mujoco.mj_kinematics(m, d)
        mujoco.mj_comPos(m, d)
        mujoco.mj_energyPos(m, d)
        mujoco.mj_crb(m, d)  # fills d.M for mj_energyVel
        mujoco.mj_energyVel(m, d)
        return float(d.energy[0] + d.energy[1])
