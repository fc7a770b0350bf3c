"""The defaults of ``identify``'s options, declared once (light: the command
line's ``--help`` reads them without importing the estimation)."""

#: Default low-pass cut-off, Hz.
DEFAULT_CUTOFF = 20.0
#: Default speed below which a rail equation is not fitted, m/s.
DEFAULT_V_MIN = 0.01
#: Largest accepted condition number of the column-normalised regressor.
DEFAULT_COND_MAX = 1000.0
