"""Analytic plant: the exact rigid-rod model integrated with classical RK4.

Rail friction f_fric = -b qd - Fc tanh(qd / v_c) (Coulomb smoothed over v_c).
Near qd = 0 the smoothed friction is a damper of rate (b + Fc / v_c) / m, so
classical RK4 is stable only while ``physics_dt * (b + Fc / v_c) / m_min <=
2.785`` (the real-axis limit of RK4's stability region), with m_min the
smallest eigenvalue of the mass matrix over the workspace. Beyond it RK4
adds energy (a run with Fc = 1e5 N once left the workspace at 46 m/s and
was reported complete); such a plant is refused before anything runs, with
the largest step and the smallest smoothing velocity that would work.
"""

from __future__ import annotations

import numpy as np

from .. import _kernels as K
from .. import status as S
from .._jit import kernel
from .._util import Layout
from ..params import N_DYNAMICS
from ..dynamics import RigidRodModel
from ..errors import ParameterError
from ..schema import Field, Schema, real
from .base import COMMON, READ_SIG, STEP_SIG, Plant, check_reset_state

#: real-axis stability limit of classical RK4, |lambda dt| <= 2.785
RK4_REAL_LIMIT = 2.785

#: the plant's packed floats: the robot, the model's coefficients, viscous and Coulomb
#: friction, v_c, the RK4 step, then the state q, qd
PF = Layout(rp=N_DYNAMICS, coef=5, viscous=3, coulomb=3, v_c=1, dt=1, q=3, qd=3)
_RP, _CO, _VI, _CU, _VC, _DT, _Q, _QD, _N = PF.bounds


@kernel(signature=READ_SIG)
def rigid_read(pf, pi, q, qd, p, diag, info):
    for i in range(3):
        q[i] = pf[_Q + i]
        qd[i] = pf[_QD + i]
    pp, st = K.fk(pf[_RP:_CO], q)
    for i in range(3):
        p[i] = pp[i]
    if st != K.OK:
        return S.DIVERGED
    for i in range(3):
        if not (np.isfinite(q[i]) and np.isfinite(qd[i])):
            return S.DIVERGED
    return S.OK


@kernel(signature=STEP_SIG)
def rigid_step(pf, pi, f, fe, n, f_applied, info):
    ft = np.empty(3)
    for i in range(3):
        f_applied[i] = f[i]
        ft[i] = f[i] + fe[i]
    q, qd, st = K.rk4_steps(pf[_RP:_CO], pf[_CO:_VI], pf[_Q:_QD], pf[_QD:_N], ft, pf[_DT], n,
                            pf[_VI:_CU], pf[_CU:_VC], pf[_VC])
    if st != K.OK:
        return S.DIVERGED
    for i in range(3):
        pf[_Q + i] = q[i]
        pf[_QD + i] = qd[i]
    return S.OK


def min_mass_eigenvalue(model, n_z: int = 6, n_ang: int = 12) -> float:
    """Smallest eigenvalue of M (kg) over a grid of the workspace (reachable
    points of radii 0..R/2 at heights z_min..z_max)."""
    r = model.robot
    lo = np.inf
    for z in np.linspace(r.z_min, r.z_max, n_z):
        for rad in (0.0, 0.25 * r.R, 0.5 * r.R):
            for a in np.linspace(0.0, 2 * np.pi, n_ang, endpoint=False):
                q, st = K.ik(r.packed, np.array([rad * np.cos(a), rad * np.sin(a), z]))
                if st != K.OK:
                    continue
                M, _, _, _, _, st = K.terms(r.packed, model.coef, q, np.zeros(3))
                if st == K.OK:
                    lo = min(lo, float(np.linalg.eigvalsh(M)[0]))
    return lo


class RigidRodPlant(Plant):
    """The exact slender-rod dynamics (:class:`~lindelta.dynamics.RigidRodModel`)
    of ``robot``, integrated in joint space with fixed-step RK4.

    Options (``schema``): physics_dt (s), viscous (N s/m), coulomb (N),
    coulomb_velocity (m/s).
    """

    name = "rigid-rod"
    label = "analytic rigid-rod"
    summary_text = "the exact rigid-rod model, RK4"
    read = rigid_read
    step_fn = rigid_step
    max_physics_dt = 0.1
    chunk_ticks = 2000
    schema = COMMON | Schema(
        coulomb_velocity=Field(real(positive=True), 1e-3, "m/s",
                               "smoothing velocity of the Coulomb friction"),
    )

    @classmethod
    def validate(cls, robot, options: dict) -> None:
        """Refuse rail friction too stiff for RK4 at this step (module docstring)."""
        viscous = np.broadcast_to(np.asarray(options.get("viscous", 0.0), float), (3,))
        coulomb = np.broadcast_to(np.asarray(options.get("coulomb", 0.0), float), (3,))
        v_c = float(options.get("coulomb_velocity", 1e-3))
        dt = float(options.get("physics_dt", 1e-3))
        with np.errstate(over="ignore"):  # huge friction: damping = inf, refused below
            damping = float(np.max(viscous + coulomb / v_c))
        if damping > 0:
            m_min = min_mass_eigenvalue(RigidRodModel(robot))
            if damping * dt / m_min > RK4_REAL_LIMIT:
                dt_max = RK4_REAL_LIMIT * m_min / damping
                fc = float(np.max(coulomb))
                vmin = fc * dt / (RK4_REAL_LIMIT * m_min - float(np.max(viscous)) * dt) \
                    if RK4_REAL_LIMIT * m_min > float(np.max(viscous)) * dt else np.inf
                if dt_max > 1e-12:
                    hint = (f"use physics_dt <= {dt_max:.3g} s" +
                            (f" or coulomb_velocity >= {vmin:.3g} m/s"
                             if fc > 0 and np.isfinite(vmin) else ""))
                else:  # no step would do: the friction itself is out of scale
                    hint = ("no physics step is small enough: lower the friction (viscous in "
                            "N s/m, coulomb in N) or raise coulomb_velocity (m/s)")
                reason = (f"rail friction too stiff for RK4 at physics_dt = {dt:g} s: "
                          f"(viscous + coulomb / coulomb_velocity) / m_min * dt = "
                          f"{damping * dt / m_min:.3g} exceeds RK4's stability limit "
                          f"{RK4_REAL_LIMIT} (m_min = {m_min:.3g} kg, the smallest mass "
                          f"eigenvalue over the workspace); {hint}")
                raise ParameterError(f"plant rigid-rod: {reason}",
                                     keys=("coulomb" if fc > 0 else "viscous", "physics_dt"),
                                     reason=reason)

    def _build(self):
        self.validate(self.robot, self.options)
        self.model = RigidRodModel(self.robot)
        self.coulomb_velocity = float(self.options["coulomb_velocity"])
        self.pf = np.zeros(_N)
        self.pf[_RP:_CO] = self.robot.packed
        self.pf[_CO:_VI] = self.model.coef
        self.pf[_VI:_CU] = self.viscous
        self.pf[_CU:_VC] = self.coulomb
        self.pf[_VC] = self.coulomb_velocity
        self.pf[_DT] = self.physics_dt
        self.pi = np.zeros(1, dtype=np.int64)

    def reset(self, q, qd):
        q, qd = check_reset_state(q, qd)
        self.pf[_Q:_QD] = q
        self.pf[_QD:_N] = qd

    @property
    def q(self):
        return self.pf[_Q:_QD].copy()

    @property
    def qd(self):
        return self.pf[_QD:_N].copy()

    def settings(self):
        return {**super().settings(), "integrator": "rk4",
                "coulomb_velocity_m_s": self.coulomb_velocity}
