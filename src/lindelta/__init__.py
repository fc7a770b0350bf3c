"""lindelta: model, simulate and control prismatic-input (linear) delta robots.

Conventions (frame, tower order, signs) are those of ``docs/conventions.md``,
stated in :mod:`lindelta.params` and ``docs/derivations.md``.

The public names below are imported on first use (PEP 562), so that
``import lindelta`` (and the command line's ``--help``) loads neither numpy
nor numba; ``lindelta.simulate``, ``lindelta.Controller``, ... work as
before.
"""

from ._lazy import lazy_exports as _lazy_exports

#: public name -> the module that defines it
_EXPORTS = {
    "RobotParams": ".params", "MassSplitModel": ".dynamics", "RigidRodModel": ".dynamics",
    "ComputedTorque": ".controllers", "PID": ".controllers", "JointReference": ".controllers",
    "ADRC": ".controllers", "AdaptiveComputedTorque": ".controllers",
    "ESOPDPlus": ".controllers", "PDFeedforward": ".controllers", "PDGravity": ".controllers",
    "SlidingMode": ".controllers", "TaskSpaceCTC": ".controllers",
    "Controller": ".controllers", "law": ".controllers",
    "RigidRodPlant": ".plants", "Helix": ".trajectories", "Hold": ".trajectories",
    "SimResult": ".simulation", "simulate": ".simulation", "SensorModel": ".sensor",
    "ConfigError": ".errors", "LindeltaError": ".errors", "OutputError": ".errors",
    "ParameterError": ".errors", "SimulationError": ".errors", "WorkspaceError": ".errors",
    "kernel": "._jit", "Field": ".schema", "Schema": ".schema",
}

__all__ = [
    "RobotParams", "MassSplitModel", "RigidRodModel", "ComputedTorque", "PID",
    "JointReference", "RigidRodPlant", "Helix", "Hold", "simulate", "SimResult",
    "SensorModel", "LindeltaError", "ConfigError", "ParameterError", "WorkspaceError",
    "SimulationError", "OutputError", "__version__", "kernel", "law", "Controller", "Field",
    "Schema",
    "PDGravity", "PDFeedforward", "TaskSpaceCTC", "SlidingMode", "ADRC", "ESOPDPlus",
    "AdaptiveComputedTorque",
]

_getattr, __dir__ = _lazy_exports(__name__, _EXPORTS, globals())


def __getattr__(name):
    if name == "__version__":
        from importlib.metadata import PackageNotFoundError, version

        try:
            value = version("lindelta")
        except PackageNotFoundError:  # pragma: no cover
            value = "0.0.0+unknown"
        globals()["__version__"] = value
        return value
    return _getattr(name)


def __dir__():  # noqa: F811  (the lazy names and the version)
    return sorted(set(globals()) | set(_EXPORTS) | {"__version__"})
