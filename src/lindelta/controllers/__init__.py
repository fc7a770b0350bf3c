"""Controllers: each one module, registered by defining it.

See :mod:`lindelta.controllers.base` for what a controller declares, and
``docs/architecture.md`` for a worked example of a user's own controller.
"""

from .base import (CONTROLLERS, LAW_SIG, Controller, JointReference, as_force_limit, as_gain,
                   law, make_controller)
from . import ctc as _ctc, pid as _pid  # noqa: F401  (register the built-ins)
from .adaptive import AdaptiveComputedTorque  # noqa: E402  (issue 10)
from . import adrc, esopd, pdff, pdg, smc, tsctc  # noqa: F401  (issue 9's controllers)
from .ctc import ComputedTorque
from .pid import PID
from .adrc import ADRC
from .esopd import ESOPDPlus
from .pdff import PDFeedforward
from .pdg import PDGravity
from .smc import SlidingMode
from .tsctc import TaskSpaceCTC

__all__ = ["Controller", "ComputedTorque", "PID", "PDGravity", "PDFeedforward", "TaskSpaceCTC",
           "SlidingMode", "ADRC", "ESOPDPlus", "AdaptiveComputedTorque", "JointReference",
           "CONTROLLERS", "LAW_SIG",
           "law", "make_controller", "as_gain", "as_force_limit"]
