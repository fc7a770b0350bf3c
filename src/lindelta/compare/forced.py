"""A rigid-rod plant with a constant external force on the rails.

The disturbance scenario of ``lindelta compare`` needs a force that no
controller knows about. :func:`lindelta.simulate` has no such input (the
lead may add an ``external_force`` option to it later), so the force lives
in the plant: :class:`ForcedRigidRodPlant` is the rigid-rod plant whose
sliders feel ``f + f_ext`` (f_ext (3,) N, constant). The force it reports
as applied is the actuator's, f. It is not registered as a config plant
type: ``compare`` builds it from a scenario's ``disturbance_force``.
"""

from __future__ import annotations

import numpy as np

from .. import _kernels as K
from .. import status as S
from .._jit import kernel
from ..plants.base import STEP_SIG
from ..plants.rigid_rod import RigidRodPlant

# RigidRodPlant's pf layout, then f_ext (3)
_RP, _CO, _VI, _CU, _VC, _DT, _Q, _QD, _N = 0, 17, 22, 25, 28, 29, 30, 33, 36
_FX = _N


@kernel(signature=STEP_SIG)
def forced_step(pf, pi, f, n, f_applied, info):
    fe = np.empty(3)
    for i in range(3):
        f_applied[i] = f[i]
        fe[i] = f[i] + pf[_FX + i]
    q, qd, st = K.rk4_steps(pf[_RP:_CO], pf[_CO:_VI], pf[_Q:_QD], pf[_QD:_N], fe, pf[_DT], n,
                            pf[_VI:_CU], pf[_CU:_VC], pf[_VC])
    if st != K.OK:
        return S.DIVERGED
    for i in range(3):
        pf[_Q + i] = q[i]
        pf[_QD + i] = qd[i]
    return S.OK


class ForcedRigidRodPlant(RigidRodPlant):
    """The rigid-rod plant with a constant external force ``f_ext`` (3,) N on
    the three sliders (along the rails), unknown to the controller."""

    step_fn = forced_step

    def __init__(self, robot, f_ext=(0.0, 0.0, 0.0), **options):
        self.f_ext = np.broadcast_to(np.asarray(f_ext, dtype=float), (3,)).copy()
        if not np.isfinite(self.f_ext).all():
            from ..errors import ParameterError
            raise ParameterError(f"disturbance_force must be finite (N), got {f_ext!r}",
                                 keys="disturbance_force")
        super().__init__(robot, **options)

    def _build(self):
        super()._build()
        self.pf = np.concatenate([self.pf, self.f_ext])

    def settings(self):
        return {**super().settings(), "external_force_n": self.f_ext.tolist()}
