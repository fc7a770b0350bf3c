"""Geometric calibration of the linear delta (``docs/calibration.md``).

* :mod:`lindelta.geometry` - the 18-parameter error model, IK/FK with errors,
  Jacobians;
* :mod:`.estimate` - identifiability (SVD) and the bounded least-squares fit;
* :mod:`.plan` - D-optimal measurement poses;
* :mod:`.firmware` - Klipper's delta model, its fits, the printer.cfg fragment;
* :mod:`.data` - measurement CSV formats; :mod:`.report` - outputs;
* :mod:`.study` - simulated study; :mod:`.cli` - ``lindelta calibrate``.
"""

from .estimate import FitError, FitResult, Identifiability, fit, identifiability
from ..geometry import NAMES, Geometry, GeometryErrors
from .report import load_geometry

__all__ = ["Geometry", "GeometryErrors", "NAMES", "fit", "identifiability", "FitError",
           "FitResult", "Identifiability", "load_geometry"]
