"""Correlation and complexity of mode shapes: MAC, modal phase collinearity (MPC) and mean phase
deviation (MPD).

References
----------
R. J. Allemang, D. L. Brown, "A correlation coefficient for modal vector analysis", IMAC I, 1982.
R. S. Pappa, K. B. Elliott, A. Schenk, "Consistent-mode indicator for the eigensystem
realization algorithm", J. Guid. Control Dyn. 16 (1993) 852-858 (MPC).
E. Reynders, J. Houbrechts, G. De Roeck, "Fully automated (operational) modal analysis", Mech.
Syst. Signal Process. 29 (2012) 228-250 (MPD).
"""

from __future__ import annotations

import numpy as np


def mac(a: np.ndarray, b: np.ndarray) -> float:
    """Modal assurance criterion |a^H b|^2 / ((a^H a)(b^H b)) of two shapes, in [0, 1].

    Parameters
    ----------
    a, b : ndarray of complex, shape (n,)
        Two shapes on the same points.

    Returns
    -------
    float
        MAC in [0, 1] (0 where a shape is zero).
    """
    a, b = np.asarray(a), np.asarray(b)
    den = float(np.vdot(a, a).real * np.vdot(b, b).real)
    return float(abs(np.vdot(a, b)) ** 2 / den) if den > 0 else 0.0


def mac_matrix(shapes: list[np.ndarray], others: list[np.ndarray] | None = None) -> np.ndarray:
    """MAC of every shape against every other (AutoMAC), or against `others`.

    Parameters
    ----------
    shapes : list of ndarray
        Shapes on the same points.
    others : list of ndarray, optional
        Shapes to compare with (`shapes` by default).

    Returns
    -------
    ndarray, shape (len(shapes), len(others))
        The MAC values.
    """
    a = np.asarray(shapes, dtype=complex).reshape(len(shapes), -1)
    b = a if others is None else np.asarray(others, dtype=complex).reshape(len(others), -1)
    den = np.outer(np.sum(np.abs(a) ** 2, axis=1), np.sum(np.abs(b) ** 2, axis=1))
    num = np.abs(np.conj(a) @ b.T) ** 2
    return np.divide(num, den, out=np.zeros(den.shape), where=den > 0)


def mpc(shape: np.ndarray) -> float:
    """Modal phase collinearity: 1 for a real (normal) mode, 0 for a fully complex one.

    Parameters
    ----------
    shape : ndarray of complex, shape (n,)
        A mode shape.

    Returns
    -------
    float
        MPC in [0, 1].
    """
    x, y = np.asarray(shape).real, np.asarray(shape).imag
    sxx, syy, sxy = float(x @ x), float(y @ y), float(x @ y)
    if sxy == 0:
        return 1.0
    eta = (syy - sxx) / (2 * sxy)
    root = sxy * np.sqrt(eta ** 2 + 1)
    l1, l2 = (sxx + syy) / 2 + root, (sxx + syy) / 2 - root
    return float(((l1 - l2) / (l1 + l2)) ** 2)


def mpd_deg(shape: np.ndarray) -> float:
    """Mean phase deviation (degrees) of the shape's components from their best straight line
    in the complex plane, weighted by magnitude: 0 for a real mode.

    Parameters
    ----------
    shape : ndarray of complex, shape (n,)
        A mode shape.

    Returns
    -------
    float
        MPD, degrees.
    """
    s = np.asarray(shape)
    mag = np.abs(s)
    if mag.sum() == 0:
        return 0.0
    _, _, vt = np.linalg.svd(np.column_stack([s.real, s.imag]), full_matrices=False)
    # the minor direction: the second row, or for one component the normal to the first
    v12, v22 = (vt[1, 0], vt[1, 1]) if vt.shape[0] > 1 else (-vt[0, 1], vt[0, 0])
    num = np.abs(s.real * v22 - s.imag * v12)
    cos = np.clip(num / (np.sqrt(v12 ** 2 + v22 ** 2) * np.where(mag > 0, mag, 1.0)), 0, 1)
    return float(np.degrees(np.sum(mag * np.arccos(cos)) / mag.sum()))


def mode_indicator(fs) -> np.ndarray:
    """The complex mode indicator function of an FRF set: the singular values of its FRF matrix
    (responses by references) on each line, largest first, in the records' own form (Shih,
    Tsuei, Allemang and Brown, *Mech. Syst. Signal Process.* 2 (1988) 367). Each peak of the
    first is a mode; with two references or more, two modes at one frequency peak in the first
    two. An entry the set does not hold counts as zero.

    Parameters
    ----------
    fs : FRFSet
        The set (:class:`pipeline.modal.frfset.FRFSet`).

    Returns
    -------
    ndarray, shape (min(n_responses, n_references), n_lines)
        The singular values, in the unit of the records.
    """
    at = fs.matrix()
    own = (2j * np.pi * fs.freq_hz) ** fs.order  # receptance-like back to the records' form
    h = np.where(at[None] >= 0, (fs.g * own)[at].transpose(2, 0, 1), 0.0)
    return np.linalg.svd(h, compute_uv=False).T
