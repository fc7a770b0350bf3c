"""Standard errors that cover the truth (issue 18, item 9).

The residuals of the fit are correlated in time: the forces enter as the
mid-point of the hold, (f_(k-1) + f_k) / 2 (white noise becomes MA(1)),
the positions are low-passed and differentiated, and a drive's force
signal is itself filtered. The white-noise formula s^2 (A^T A)^-1 then
understates the spread (measured: 0.74 of it with white force noise, 0.2
with AR(1) noise of rho = 0.95), and the Newey-West estimator
(``estimation.hac_covariance``) does not.

The test: one simulated printer run (the exact plant, so the model has no
structural error), 40 fixed noise seeds, 9 parameters: 360 estimates per
noise kind, each counted as covered if within 2 standard errors of the
true value. With standard errors that are right each estimate is covered
with probability 0.9545, and the number not covered is binomial
B(360, 0.0455) (mean 16.4) if the estimates were independent; the bound
``misses <= 36`` (coverage >= 90 %) fails with probability 4e-6 then, and
stays far out of reach of the correlation between the nine estimates of one
log (it would take a 4.7-fold variance inflation to reach it at 3 sigma).
The white-noise formula misses 9 % of them with white noise (32 of 360
here: it passes the bound, though its standard errors are 0.74 of the
spread) and most of them with AR(1) noise.
"""

import numpy as np
import pytest
from scipy.signal import lfilter

from lindelta.identification import estimation as S
from lindelta import regressor as R
from identification_common import PRINTER, simulated_run

SEEDS = range(40)
MAX_MISSES = 36


def _estimates(kind):
    res, true, fr = simulated_run("printer", "rigid-rod")
    truth = R.physical_parameters(true, "exact", fr)
    q = np.round(res.q / 1e-6) * 1e-6
    peak = np.abs(res.f).max()
    th, se, white = [], [], []
    for seed in SEEDS:
        e = np.random.default_rng(1000 + seed).normal(size=res.f.shape)
        if kind == "ar90":
            e = lfilter([np.sqrt(1 - 0.9 ** 2)], [1.0, -0.9], e, axis=0)
        ident = S.identify(S.Log(res.t, q, res.f + 0.02 * peak * e, "sim"), PRINTER)
        th.append(ident.theta)
        se.append(ident.se)
        white.append(getattr(ident, "se_white", ident.se))   # (absent before issue 18)
    return truth, np.array(th), np.array(se), np.array(white)


@pytest.mark.parametrize("kind", ["white", "ar90"])
def test_two_standard_errors_cover_the_truth(kind):
    truth, th, se, white = _estimates(kind)
    misses = int((np.abs(th - truth) > 2 * se).sum())
    assert misses <= MAX_MISSES, (misses, th.size)
    # and they are not merely inflated: the reported standard error is the
    # spread of the estimates over the seeds (40 seeds: +-11 % sampling error)
    ratio = se.mean(axis=0) / th.std(axis=0, ddof=1)
    assert ratio.min() > 0.75 and ratio.max() < 1.33, ratio
    if kind == "ar90":   # the white-noise formula, reported beside it, does not cover
        assert int((np.abs(th - truth) > 2 * white).sum()) > MAX_MISSES


if __name__ == "__main__":   # the figures docs/identification.md quotes
    for kind in ("white", "ar90"):
        truth, th, se, white = _estimates(kind)
        spread = th.std(axis=0, ddof=1)
        print(f"{kind}: within 2 se {int((np.abs(th - truth) <= 2 * se).sum())} of {th.size} "
              f"(white-noise formula {int((np.abs(th - truth) <= 2 * white).sum())}); se / spread "
              f"{(se.mean(0) / spread).min():.2f}-{(se.mean(0) / spread).max():.2f} (white-noise "
              f"formula {(white.mean(0) / spread).min():.2f}-{(white.mean(0) / spread).max():.2f})")
