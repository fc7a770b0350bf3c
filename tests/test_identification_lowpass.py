"""identify's low-pass (lindelta.identification.lowpass) against SciPy's
butter + sosfiltfilt, which it replaces to keep scipy.signal's import out of
``lindelta identify``."""

import numpy as np
import pytest
from scipy.signal import butter, sosfiltfilt

from lindelta.identification.lowpass import butter_sos, sosfiltfilt as lowpass_filtfilt


@pytest.mark.parametrize("order", [2, 4, 6, 8])
@pytest.mark.parametrize("cutoff,fs", [(20.0, 1000.0), (3.0, 100.0), (200.0, 1000.0)])
def test_even_orders_match_scipy_bit_for_bit(order, cutoff, fs):
    ref = butter(order, cutoff, btype="low", fs=fs, output="sos")
    sos = butter_sos(order, cutoff, fs)
    assert np.array_equal(sos, ref)
    x = np.random.default_rng(order).normal(size=(2000, 3)).cumsum(axis=0)
    assert np.array_equal(lowpass_filtfilt(sos, x), sosfiltfilt(ref, x, axis=0))


@pytest.mark.parametrize("order", [1, 3, 5])
def test_odd_orders_are_the_same_filter(order):
    ref = butter(order, 20.0, btype="low", fs=1000.0, output="sos")
    x = np.random.default_rng(order).normal(size=(2000, 2)).cumsum(axis=0)
    y = lowpass_filtfilt(butter_sos(order, 20.0, 1000.0), x)
    assert np.allclose(y, sosfiltfilt(ref, x, axis=0), rtol=0, atol=1e-12 * np.abs(x).max())
    # and with SciPy's own sections the filtering itself is bit for bit
    assert np.array_equal(lowpass_filtfilt(ref, x), sosfiltfilt(ref, x, axis=0))


def test_one_dimensional_input_and_too_short():
    sos = butter_sos(4, 20.0, 1000.0)
    x = np.sin(np.linspace(0, 20, 500))
    assert np.array_equal(lowpass_filtfilt(sos, x), sosfiltfilt(sos, x))
    with pytest.raises(ValueError, match="longer than 15 samples"):
        lowpass_filtfilt(sos, x[:15])
    with pytest.raises(ValueError, match="cutoff"):
        butter_sos(4, 600.0, 1000.0)
