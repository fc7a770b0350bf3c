"""Geometric calibration of the linear delta (``docs/calibration.md``).

* :mod:`lindelta.geometry` - the 18-parameter error model, IK/FK with errors,
  Jacobians;
* :mod:`.estimate` - identifiability (SVD) and the bounded least-squares fit;
* :mod:`.plan` - D-optimal measurement poses;
* :mod:`.firmware` - Klipper's delta model, its fits, the printer.cfg fragment;
* :mod:`.data` - measurement CSV formats; :mod:`.report` - outputs;
* :mod:`.study` - simulated study; :mod:`.cli` - ``lindelta calibrate``.
"""

from .._lazy import lazy_exports

__all__ = ["Geometry", "GeometryErrors", "NAMES", "fit", "identifiability", "FitError",
           "FitResult", "Identifiability", "load_geometry"]

# imported on first use: ``lindelta calibrate --help`` imports none of it
__getattr__, __dir__ = lazy_exports(__name__, {
    **{n: "estimate" for n in ("FitError", "FitResult", "Identifiability", "fit",
                               "identifiability")},
    **{n: "lindelta.geometry" for n in ("NAMES", "Geometry", "GeometryErrors")},
    "load_geometry": "report"}, globals())
