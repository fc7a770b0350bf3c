"""Dynamic identification of linear delta robots (issue 10).

* :mod:`~lindelta.regressor`: f = Y(q, qd, qdd) theta for the
  exact and the lumped model, and the rank analysis (base parameters).
* :mod:`~lindelta.identification.excitation`: exciting trajectories (finite
  Fourier series optimised for the condition number of the regressor).
* :mod:`~lindelta.identification.estimation`: logs, filtering, bounded least
  squares, identified robot and report.

The derivation is in ``docs/derivations.md``, section 7.
"""

from ..regressor import (COEF_NAMES, PARAMETRISATIONS, base_parameters, condition_number,
                        model_regressor, physical_parameters, stack)

__all__ = ["COEF_NAMES", "PARAMETRISATIONS", "base_parameters", "condition_number",
           "model_regressor", "physical_parameters", "stack"]
