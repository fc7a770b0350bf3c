"""lindelta: model, simulate and control prismatic-input (linear) delta robots.

Conventions (frame, tower order, signs) are those of ``docs/conventions.md``,
stated in :mod:`lindelta.params` and ``docs/derivations.md``.
"""

from importlib.metadata import PackageNotFoundError, version as _version

from .controllers import PID, ComputedTorque, JointReference
from .controllers import (ADRC, AdaptiveComputedTorque, ESOPDPlus, PDFeedforward, PDGravity,
                          SlidingMode, TaskSpaceCTC)
from .dynamics import MassSplitModel, RigidRodModel
from .errors import (ConfigError, LindeltaError, OutputError, ParameterError,
                     SimulationError, WorkspaceError)
from .params import RobotParams
from .plants import RigidRodPlant
from .sensor import SensorModel
from .simulation import SimResult, simulate
from .trajectories import Helix, Hold
from ._jit import kernel
from .controllers import Controller, law
from .schema import Field, Schema

try:
    __version__ = _version("lindelta")
except PackageNotFoundError:  # pragma: no cover
    __version__ = "0.0.0+unknown"

__all__ = [
    "RobotParams", "MassSplitModel", "RigidRodModel", "ComputedTorque", "PID",
    "JointReference", "RigidRodPlant", "Helix", "Hold", "simulate", "SimResult",
    "SensorModel", "LindeltaError", "ConfigError", "ParameterError", "WorkspaceError",
    "SimulationError", "OutputError", "__version__", "kernel", "law", "Controller", "Field",
    "Schema",
    "PDGravity", "PDFeedforward", "TaskSpaceCTC", "SlidingMode", "ADRC", "ESOPDPlus",
    "AdaptiveComputedTorque",
]
