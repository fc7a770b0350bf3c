"""Lazy attributes of a package (PEP 562): a name is imported from its
module the first time it is used, so importing the package costs nothing."""

from __future__ import annotations

import importlib


def lazy_exports(package: str, table: dict, namespace: dict):
    """``(__getattr__, __dir__)`` for the package ``package`` whose public
    names come from modules: ``table`` maps a name to the module (relative to
    the package, e.g. ``"base"`` or ``".simulation"``, or absolute) that
    defines it; ``namespace`` is the package's ``globals()``, where a name is
    kept once it has been imported."""

    def __getattr__(name):
        mod = table.get(name)
        if mod is None:
            # a subpackage or module of the package (``lindelta.plants``,
            # ``lindelta.kinematics``): imported as ``import lindelta`` once did
            from importlib.util import find_spec

            if not name.startswith("__") and find_spec(f"{package}.{name}"):
                value = importlib.import_module(f"{package}.{name}")
                namespace[name] = value
                return value
            raise AttributeError(f"module {package!r} has no attribute {name!r}")
        target = mod if mod.startswith("lindelta") else \
            f"{package}{mod if mod.startswith('.') else '.' + mod}"
        value = getattr(importlib.import_module(target), name)
        namespace[name] = value
        return value

    def __dir__():
        return sorted(set(namespace) | set(table))

    return __getattr__, __dir__
