"""Controllers: each one module, registered by defining it.

See :mod:`lindelta.controllers.base` for what a controller declares, and
``docs/architecture.md`` for a worked example of a user's own controller.
"""

from .base import (CONTROLLERS, LAW_SIG, Controller, JointReference, as_force_limit, as_gain,
                   law, make_controller)
from . import ctc as _ctc, pid as _pid  # noqa: F401  (register the built-ins)
from .ctc import ComputedTorque
from .pid import PID

__all__ = ["Controller", "ComputedTorque", "PID", "JointReference", "CONTROLLERS", "LAW_SIG",
           "law", "make_controller", "as_gain", "as_force_limit"]
