"""The coverage density of chapter 4: per-target kernel (4-15b), map density (4-8), exact density.

Grid convention: maps are row-major ``(rows, cols)`` arrays; cell ``(r, c)`` (row ``r`` from
the south edge, column ``c`` from the west edge) has flat index ``r * cols + c`` and centre
``((c + 0.5) h, (r + 0.5) h)`` [m] in the ``map`` frame (x east along columns, y north along
rows), ``h`` the resolution [m] (the chapter 2/3 grid times ``h``).

Kernel (4-15b) (printed as a second "(4-15)" at L1623, E21), kept AS PRINTED (E20, O4-8):

    kern(q, q_c) = 1 / (sigma sqrt(2 pi)) * exp(-||q - q_c||^2 / (2 sigma^2))

This is the 1-D normalisation used in 2-D: one bump integrates to ``sigma sqrt(2 pi)`` [m]
(175.5 m at sigma = 70 m), not 1.  Centroids do not depend on the scale; H and M do.

Density (4-8), L1546, with the cell-centre rule (E19): a cell's probability is placed at its
centre,

    phi(q) = sum_{maps i} sum_{cells c} P(E_c^i) kern(q, centre(c)).

The printed (4-8) integrates the kernel over the cell, which is (4-7) times ``A_c``; its
average ``(1/A_c) int_cell kern`` differs from the centre value by 7.4e-4 (relative) at
sigma = 70 m, h = 10 m.  Evaluated at the cell centres this is a 2-D linear convolution of
the summed maps with the kernel sampled at the cell offsets, with zero padding outside the
grid (no probability lives there).  It is computed with ``scipy.signal.fftconvolve`` on the
FULL kernel (offsets up to the grid size, no truncation), which gives the double sum to
rounding in O(n log n).  ``scipy.ndimage.gaussian_filter`` is not used: it truncates the
kernel (4 sigma by default) and renormalises the sampled kernel to unit sum, neither of which
is (4-8) with the printed kernel.

The exact density (spec 1.3 step 6, L1647) is ``phi_exact(q) = sum_i kern(q, T_i)`` over the
real target positions ``T_i`` only (no virtual target, O4-2).
"""

from __future__ import annotations

import numpy as np
from scipy.signal import fftconvolve

from coopsearch_agent.core import grid as _grid

_INV_SQRT_2PI = 1.0 / np.sqrt(2.0 * np.pi)


# ----------------------------------------------------------------------------- validation


def _check_positive(value, name: str, unit: str) -> float:
    out = float(value)
    if not (np.isfinite(out) and out > 0.0):
        raise ValueError(f'{name} must be finite and > 0 [{unit}], got {value!r}')
    return out


def _check_maps(maps) -> np.ndarray:
    arr = np.asarray(maps, dtype=float)
    if arr.ndim == 2:
        arr = arr[None]
    if arr.ndim != 3 or arr.shape[1] < 1 or arr.shape[2] < 1:
        raise ValueError(
            f'maps must be (rows, cols) or (n_maps, rows, cols), got shape {np.shape(maps)}'
        )
    if not np.all(np.isfinite(arr)) or np.any(arr < 0.0):
        raise ValueError('maps must be finite and >= 0')
    return arr


def _check_xy(arr, name: str) -> np.ndarray:
    out = np.asarray(arr, dtype=float)
    if out.ndim != 2 or out.shape[1] != 2:
        raise ValueError(f'{name} must be an (n, 2) array [m], got shape {np.shape(arr)}')
    if not np.all(np.isfinite(out)):
        raise ValueError(f'{name} must be finite')
    return out


# ----------------------------------------------------------------------------- public API


def gauss_kernel_1d_norm(dist_m, sigma_m) -> np.ndarray:
    """The kernel (4-15b) as printed, with the 1-D normalisation (E20).

    Parameters
    ----------
    dist_m : array_like
        Distances ``||q - q_c||`` [m], any shape.
    sigma_m : float
        Standard deviation [m], > 0 (70 m in 4.3.3, L1626; 0.2 m in 4.3.4, L1717).

    Returns
    -------
    ndarray
        ``exp(-d^2 / (2 sigma^2)) / (sigma sqrt(2 pi))`` [1/m], the shape of ``dist_m``.
    """
    sigma = _check_positive(sigma_m, 'sigma_m', 'm')
    d = np.asarray(dist_m, dtype=float)
    if np.any(np.isnan(d)):
        raise ValueError('dist_m must not be NaN')
    return _kern_d2(d * d, sigma)


def _kern_d2(d2: np.ndarray, sigma: float) -> np.ndarray:
    return (_INV_SQRT_2PI / sigma) * np.exp(-d2 / (2.0 * sigma * sigma))


def grid_centres_m(shape, h_m) -> np.ndarray:
    """Cell centres of a ``(rows, cols)`` grid in row-major order.

    Parameters
    ----------
    shape : (rows, cols)
        Grid shape.
    h_m : float
        Resolution (cell side) [m], > 0.

    Returns
    -------
    (rows * cols, 2) ndarray
        Row ``r * cols + c`` is ``((c + 0.5) h, (r + 0.5) h)`` [m], so that
        ``density(...).ravel()`` lines up with it.
    """
    rows, cols = _grid.check_shape(shape)
    h = _check_positive(h_m, 'h_m', 'm')
    r, c = np.divmod(np.arange(rows * cols), cols)
    return np.stack([(c + 0.5) * h, (r + 0.5) * h], axis=1)


def density(maps, h_m, sigma_m) -> np.ndarray:
    """The density (4-8) at the cell centres, by the cell-centre rule (E19).

    Parameters
    ----------
    maps : (n_maps, rows, cols) or (rows, cols) array_like
        Probability maps, one per real target (O4-2: not the virtual target), finite, >= 0.
    h_m : float
        Resolution (cell side) [m], > 0.
    sigma_m : float
        Kernel standard deviation [m], > 0.

    Returns
    -------
    (rows, cols) ndarray
        ``phi`` [1/m] (printed kernel units), >= 0; all zeros for ``n_maps == 0``.
    """
    arr = _check_maps(maps)
    h = _check_positive(h_m, 'h_m', 'm')
    sigma = _check_positive(sigma_m, 'sigma_m', 'm')
    _, rows, cols = arr.shape
    total = arr.sum(axis=0)  # (4-8) is linear in the maps
    if not np.any(total):
        return np.zeros((rows, cols))
    dy = np.arange(-(rows - 1), rows) * h
    dx = np.arange(-(cols - 1), cols) * h
    kernel = _kern_d2(dy[:, None] ** 2 + dx[None, :] ** 2, sigma)
    # 'same' keeps the (rows, cols) block centred on offset 0: out[r, c] = sum_{r', c'}
    # total[r', c'] kernel[r - r', c - c'], zero outside the grid.
    phi = fftconvolve(total, kernel, mode='same')
    # FFT rounding leaves |values| ~1e-16 * max where the true density underflows to ~0;
    # a density is >= 0 by definition and the Voronoi cores reject negatives.
    return np.maximum(phi, 0.0)


def exact_density(points, targets, sigma_m) -> np.ndarray:
    """The exact density ``phi_exact(q) = sum_i kern(q, T_i)`` (spec 1.3 step 6, L1647).

    Parameters
    ----------
    points : (C, 2) array_like
        Where to evaluate it [m] (e.g. :func:`grid_centres_m`).
    targets : (n_t, 2) array_like
        Real target positions ``T_i`` [m] (no virtual target); ``n_t`` may be 0.
    sigma_m : float
        Kernel standard deviation [m], > 0.

    Returns
    -------
    (C,) ndarray
        ``phi_exact`` [1/m].
    """
    q = _check_xy(points, 'points')
    t = _check_xy(targets, 'targets')
    sigma = _check_positive(sigma_m, 'sigma_m', 'm')
    dx = q[:, None, 0] - t[None, :, 0]
    dy = q[:, None, 1] - t[None, :, 1]
    return gauss_kernel_1d_norm(np.hypot(dx, dy), sigma).sum(axis=1)
