"""The numpy Savitzky–Golay filter against scipy's (scipy is a dependency; only the import
of ``scipy.signal`` is avoided at run time)."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.signal import savgol_coeffs as scipy_coeffs
from scipy.signal import savgol_filter as scipy_filter

from motionsphere.savgol import savgol_coeffs, savgol_filter


@pytest.mark.parametrize("window", [5, 7, 9, 13, 21])
@pytest.mark.parametrize("deriv", [0, 1, 2])
@pytest.mark.parametrize("shape", [(None,), (200, 3), (500, 8, 3)])
def test_matches_scipy_on_random_data(window, deriv, shape):
    rng = np.random.default_rng(window * 10 + deriv)
    x = rng.normal(scale=3.0, size=(window if shape[0] is None else shape[0], *shape[1:]))
    delta = 1.0 / 60.0
    ours = savgol_filter(x, window, 2, deriv=deriv, delta=delta, axis=0)
    theirs = scipy_filter(x, window, 2, deriv=deriv, delta=delta, axis=0)
    assert ours.shape == x.shape
    np.testing.assert_allclose(ours, theirs, rtol=1e-12, atol=1e-12 * np.abs(theirs).max())


@pytest.mark.parametrize("deriv", [0, 1, 2])
def test_weights_match_scipy(deriv):
    ours = savgol_coeffs(7, 2, deriv, 0.01)
    theirs = scipy_coeffs(7, 2, deriv, 0.01, use="dot")
    np.testing.assert_allclose(ours, theirs, rtol=1e-12, atol=1e-12 * np.abs(theirs).max())


def test_other_axis_and_higher_order():
    rng = np.random.default_rng(1)
    x = rng.normal(size=(4, 300))
    for deriv in (0, 1, 3):
        np.testing.assert_allclose(savgol_filter(x, 11, 3, deriv=deriv, delta=0.5, axis=1),
                                   scipy_filter(x, 11, 3, deriv=deriv, delta=0.5, axis=1),
                                   rtol=1e-12, atol=1e-12)


def test_polynomials_are_reproduced_edges_included():
    # a quadratic is its own least-squares fit: smoothing keeps it, derivatives are exact,
    # in the middle and at both edges (the fitted edge polynomial)
    t = np.arange(40) * 0.1
    x = 2.0 - 3.0 * t + 0.5 * t**2
    np.testing.assert_allclose(savgol_filter(x, 7, 2), x, atol=1e-12)
    np.testing.assert_allclose(savgol_filter(x, 7, 2, deriv=1, delta=0.1), -3.0 + t, atol=1e-9)
    np.testing.assert_allclose(savgol_filter(x, 7, 2, deriv=2, delta=0.1), 1.0, atol=1e-8)


def test_nan_stays_in_its_windows():
    x = np.arange(30, dtype=float)
    x[15] = np.nan
    y = savgol_filter(x, 5, 2)
    assert np.all(np.isnan(y[13:18])) and np.all(np.isfinite(np.delete(y, range(13, 18))))


def test_bad_window():
    with pytest.raises(ValueError, match="odd"):
        savgol_filter(np.zeros(10), 6, 2)
    with pytest.raises(ValueError, match="longer than the data"):
        savgol_filter(np.zeros(4), 5, 2)
