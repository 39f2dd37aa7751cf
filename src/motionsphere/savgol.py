"""Savitzky–Golay smoothing and differentiation in numpy alone.

The position estimator smooths contact heights and differentiates them with a
Savitzky–Golay filter (A. Savitzky, M. J. E. Golay, "Smoothing and differentiation of data
by simplified least squares procedures", Analytical Chemistry 36 (8), 1964).  scipy has one
(``scipy.signal.savgol_filter``), but importing ``scipy.signal`` pulls in ``scipy.stats`` and
costs 1–2 s, more than the whole evaluation of a ten-minute capture; the filter itself is a
few lines of numpy.  :func:`savgol_filter` computes what scipy's does with its default edge
mode ``"interp"`` (the tests compare the two to 1e-12).
"""

from __future__ import annotations

import math

import numpy as np

__all__ = ["savgol_coeffs", "savgol_filter"]


def savgol_coeffs(
    window_length: int, polyorder: int, deriv: int = 0, delta: float = 1.0
) -> np.ndarray:
    """(window_length,) weights ``c`` of the centred filter, in dot order.

    With ``h = window_length // 2`` and the samples ``x_{t−h} … x_{t+h}`` of one window,
    the least-squares polynomial of degree ``polyorder`` through them, ``p(τ) = Σ_k a_k τ^k``
    with τ the offset from the centre, has ``a = (AᵀA)⁻¹Aᵀx`` for the Vandermonde matrix
    ``A_{jk} = (j − h)^k``; its ``deriv``-th derivative at the centre, divided by
    ``delta^deriv`` (the sample spacing), is ``deriv! a_deriv / delta^deriv = c · x``.  So ``c``
    is the least-squares solution of ``Aᵀ c = deriv! / delta^deriv · e_deriv``.
    """
    if window_length % 2 != 1 or polyorder >= window_length:
        raise ValueError("window_length must be odd and greater than polyorder")
    if deriv > polyorder:
        return np.zeros(window_length)
    half = window_length // 2
    # solved with the offsets in convolution order (last first) and reversed after, as
    # scipy's savgol_coeffs does, so the weights agree to the last bit as far as LAPACK does
    offsets = np.arange(window_length - half - 1, -half - 1, -1, dtype=np.float64)
    vander_t = offsets ** np.arange(polyorder + 1, dtype=np.float64)[:, None]  # Aᵀ
    rhs = np.zeros(polyorder + 1)
    rhs[deriv] = math.factorial(deriv) / delta**deriv
    rcond = np.finfo(np.float64).eps * window_length
    return np.linalg.lstsq(vander_t, rhs, rcond=rcond)[0][::-1].copy()


def _correlate_interior(x: np.ndarray, c: np.ndarray) -> np.ndarray:
    """``y_t = Σ_j c_j x_{t+j−h}`` for the frames ``h … T−h−1`` whose window fits, axis 0.

    Symmetric (and antisymmetric) weights, which the even (odd) derivatives have, are applied
    to the sum (difference) of the two samples a window offset apart, centre first, then the
    outer pairs inwards: the same sums in the same order as scipy's ``convolve1d``, so the
    results agree to the last bit for the same weights.
    """
    n = x.shape[0]
    h = c.size // 2
    eps = np.finfo(np.float64).eps
    symmetric = all(abs(c[h + j] - c[h - j]) <= eps for j in range(1, h + 1))
    antisymmetric = all(abs(c[h + j] + c[h - j]) <= eps for j in range(1, h + 1))
    y = x[h:n - h] * c[h]
    if symmetric or antisymmetric:
        pair = np.add if symmetric else np.subtract
        for j in range(h, 0, -1):
            y += pair(x[h - j:n - h - j], x[h + j:n - h + j]) * c[h - j]
        return y
    y = x[2 * h:] * c[-1]
    for j in range(c.size - 1):
        y += x[j:n - 2 * h + j] * c[j]
    return y


def _edge_values(
    x: np.ndarray, start: int, window_length: int, at: np.ndarray, polyorder: int,
    deriv: int, delta: float,
) -> np.ndarray:
    """The ``deriv``-th derivative of the polynomial fitted to ``x[start:start+window]``
    (each column alone, least squares), at the window positions ``at``, over ``delta^deriv``."""
    edge = x[start:start + window_length]
    flat = edge.reshape(window_length, -1)
    coeffs = np.polyfit(np.arange(window_length, dtype=np.float64), flat, polyorder)
    n = coeffs.shape[0]  # highest power first
    if deriv > 0:
        if n <= deriv:
            coeffs = np.zeros_like(coeffs[:1])
        else:
            coeffs = coeffs[:-deriv].copy()
            for k in range(deriv):
                coeffs *= np.arange(n - k - 1, deriv - k - 1, -1, dtype=np.float64)[:, None]
    pos = at.astype(np.float64)[:, None]
    values = np.zeros((at.size, flat.shape[1]))
    for row in coeffs:  # Horner's scheme
        values = values * pos + row
    return (values / delta**deriv).reshape((at.size, *edge.shape[1:]))


def savgol_filter(
    x: np.ndarray,
    window_length: int,
    polyorder: int,
    deriv: int = 0,
    delta: float = 1.0,
    axis: int = 0,
) -> np.ndarray:
    """Savitzky–Golay filter of ``x`` along ``axis``: smoothing, or a smoothed derivative.

    Each output sample is the ``deriv``-th derivative (per unit of ``delta``) of the
    least-squares polynomial of degree ``polyorder`` through the ``window_length`` samples
    centred on it (:func:`savgol_coeffs`).  The first and last ``window_length // 2``
    samples, whose window does not fit, take the polynomial fitted to the first (last)
    ``window_length`` samples, evaluated at their own positions: scipy's ``mode="interp"``.
    NaN propagates through every window it is in.

    Parameters
    ----------
    x : samples, at least ``window_length`` along ``axis``.
    window_length : odd window length, greater than ``polyorder``.
    polyorder : degree of the fitted polynomial.
    deriv : derivative order (0: smoothing).
    delta : sample spacing, e.g. ``1 / fps`` for a derivative in per-second units.
    axis : the axis along which to filter.
    """
    x = np.moveaxis(np.asarray(x, dtype=np.float64), axis, 0)
    n = x.shape[0]
    if window_length > n:
        raise ValueError(f"window_length {window_length} is longer than the data ({n})")
    c = savgol_coeffs(window_length, polyorder, deriv, delta)
    h = window_length // 2
    y = np.empty_like(x)
    y[h:n - h] = _correlate_interior(x, c)
    y[:h] = _edge_values(x, 0, window_length, np.arange(h), polyorder, deriv, delta)
    y[n - h:] = _edge_values(x, n - window_length, window_length,
                             np.arange(window_length - h, window_length), polyorder, deriv,
                             delta)
    return np.moveaxis(y, 0, axis)
