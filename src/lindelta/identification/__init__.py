"""Dynamic identification of linear delta robots.

* :mod:`~lindelta.regressor`: f = Y(q, qd, qdd) theta for the
  exact and the lumped model, and the rank analysis (base parameters).
* :mod:`~lindelta.identification.excitation`: exciting trajectories (finite
  Fourier series optimised for the condition number of the regressor).
* :mod:`~lindelta.identification.estimation`: logs, filtering, bounded least
  squares, identified robot and report.

The derivation is in ``docs/derivations.md``, section 7.
"""

from .._lazy import lazy_exports

__all__ = ["COEF_NAMES", "PARAMETRISATIONS", "base_parameters", "condition_number",
           "model_regressor", "physical_parameters", "stack"]

# imported on first use: ``lindelta identify --help`` imports none of it
__getattr__, __dir__ = lazy_exports(__name__, {n: "lindelta.regressor" for n in __all__},
                                    globals())
