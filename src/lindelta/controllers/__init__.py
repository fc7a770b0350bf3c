"""Controllers: each one module, registered by defining it.

See :mod:`lindelta.controllers.base` for what a controller declares, and
``docs/plugins.md`` for a user's own controller. The built-in controllers
are declared here by name (:data:`BUILTIN`) and each module is imported
when its name, or its class, is first used, so that importing this package
compiles no law.
"""

from .. import plugins as _plugins
from .._lazy import lazy_exports as _lazy_exports

#: the built-in controllers: config name -> the module that defines it
BUILTIN = {"ctc": "ctc", "pid": "pid", "adaptive": "adaptive", "adrc": "adrc",
           "eso-pd": "esopd", "pd-feedforward": "pdff", "pd-gravity": "pdg",
           "sliding-mode": "smc", "task-ctc": "tsctc"}
#: name -> class, the built-ins declared (the same registry as base.CONTROLLERS)
CONTROLLERS = _plugins.registry("controller")
for _name, _mod in BUILTIN.items():
    CONTROLLERS.declare(_name, f"{__name__}.{_mod}")

#: public name -> the module that defines it (imported on first access)
_LAZY = {"Controller": "base", "JointReference": "base", "LAW_SIG": "base", "law": "base",
         "make_controller": "base", "as_gain": "base", "as_force_limit": "base", "ComputedTorque": "ctc", "PID": "pid", "ADRC": "adrc",
         "ESOPDPlus": "esopd", "PDFeedforward": "pdff", "PDGravity": "pdg",
         "SlidingMode": "smc", "TaskSpaceCTC": "tsctc", "AdaptiveComputedTorque": "adaptive"}

__all__ = ["Controller", "ComputedTorque", "PID", "PDGravity", "PDFeedforward", "TaskSpaceCTC",
           "SlidingMode", "ADRC", "ESOPDPlus", "AdaptiveComputedTorque", "JointReference",
           "CONTROLLERS", "LAW_SIG",
           "law", "make_controller", "as_gain", "as_force_limit", "BUILTIN"]


__getattr__, __dir__ = _lazy_exports(__name__, _LAZY, globals())
