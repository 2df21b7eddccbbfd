"""The transfer-function model of the modal fit (:mod:`pipeline.damping.fit`) and its least
squares: the modes' pole-residue terms and the residual terms, starting poles (rational
fraction polynomial, else peaks), the weighted nonlinear refinement with its analytic
Jacobian, and the score test of a further residual term.

Model, on a receptance-like FRF G (the FRF divided by (j omega)^order)::

    G = sum_r A_r / (j w - lam_r) + A_r* / (j w - lam_r*) + R0 + U2 (j w / w_max)^2 + R2 / (j w)^2
        [+ further upper (j w / w_max)^p or lower (w_min / j w)^p terms]

The parameter vector is ``[fn_1..fn_N (Hz), zeta_1..zeta_N, a_1, b_1, ..., a_N, b_N, re R0,
im R0, re R2, im R2, re U2, im U2, then re, im of each further term]``.
"""

from __future__ import annotations

import numpy as np
from scipy.optimize import least_squares

from pipeline.damping.lines import half_power_bounds
from pipeline.poles import pole_rad_s
from pipeline.records import FRFRecord

def receptance_like(frf: FRFRecord) -> tuple[np.ndarray, np.ndarray, int]:
    """The FRF made receptance-like: divided by (j omega)^order of its response.

    Parameters
    ----------
    frf : FRFRecord
        The FRF (a mobility has order 1, an accelerance 2, others 0).

    Returns
    -------
    w : ndarray, shape (n,)
        Lines, rad/s.
    g : ndarray of complex, shape (n,)
        The receptance-like FRF.
    order : int
        The order divided out.
    """
    w = 2 * np.pi * frf.freq_hz
    order = frf.motion_order or 0
    return w, np.asarray(frf.h) / (1j * w) ** order, order


def _basis(w: np.ndarray, fn: np.ndarray, zeta: np.ndarray) -> np.ndarray:
    """Complex columns for A_r (as real + imag parts), R0, R2 and U2: shape (n, 2N + 3)."""
    s = 1j * w[:, None]
    wn = 2 * np.pi * fn[None, :]
    lam = pole_rad_s(wn, zeta[None, :])
    # A (a + j b): a * (1/(s-lam) + 1/(s-lam*)) + b * (j/(s-lam) - j/(s-lam*))
    p, q = 1 / (s - lam), 1 / (s - np.conj(lam))
    n = fn.size
    out = np.empty((w.size, 2 * n + 3), dtype=complex)
    out[:, 0:2 * n:2] = p + q
    out[:, 1:2 * n:2] = 1j * (p - q)
    out[:, 2 * n:] = _residual_columns(w, ())
    return out


def linear_coefficients(w, g, weight, fn, zeta):
    """Modal constants and residuals for fixed poles (weighted linear least squares).

    Parameters
    ----------
    w : ndarray, shape (n,)
        Lines, rad/s.
    g : ndarray of complex, shape (n,)
        The receptance-like FRF on them.
    weight : ndarray, shape (n,)
        Inverse line noise.
    fn : ndarray, shape (N,)
        Natural frequencies, Hz.
    zeta : ndarray, shape (N,)
        Damping ratios.

    Returns
    -------
    coef : ndarray, shape (2N + 6,)
        a_r, b_r per mode (A_r = a_r + j b_r), then Re/Im of R0, R2 and U2.
    cols : ndarray of complex, shape (n, 2N + 6)
        The model's columns for those coefficients.
    """
    basis = _basis(w, fn, zeta)
    n = fn.size
    # R0 and R2 are complex: expand them into real and imaginary columns
    cols = np.column_stack([basis[:, :2 * n], basis[:, 2 * n], 1j * basis[:, 2 * n],
                            basis[:, 2 * n + 1], 1j * basis[:, 2 * n + 1],
                            basis[:, 2 * n + 2], 1j * basis[:, 2 * n + 2]])
    a = np.vstack([(cols * weight[:, None]).real, (cols * weight[:, None]).imag])
    b = np.concatenate([(g * weight).real, (g * weight).imag])
    coef, *_ = np.linalg.lstsq(a, b, rcond=None)
    return coef, cols


#: Most modes whose starting poles :func:`rfp_poles` gives: its monomials of order 2N lose the
#: poles beyond it. On modes 8 Hz apart (zeta 0.02, 40 lines a mode, noise 1e-3) its worst
#: frequency was 0.08 % off at 6 modes, 0.65 % at 7 and 7-16 % at 8-11 (or no poles), where
#: peak picking's stays at 0.5-0.9 % for any number.
RFP_MAX_MODES = 6


def rfp_poles(w, g, weight, n_modes):
    """Starting poles by a Levy rational-fraction-polynomial fit of order 2N (normalised s).

    Parameters
    ----------
    w : ndarray, shape (n,)
        Lines, rad/s.
    g : ndarray of complex, shape (n,)
        The receptance-like FRF on them.
    weight : ndarray, shape (n,)
        Inverse line noise.
    n_modes : int
        N.

    Returns
    -------
    list of complex or None
        The stable poles inside the band (rad/s, upper half plane, zeta < 0.5), by frequency;
        None where fewer than N are found.
    """
    wc = np.max(w)
    s = 1j * w / wc
    order = 2 * n_modes
    num = np.column_stack([s ** k for k in range(order + 1)])
    den = np.column_stack([-g * s ** k for k in range(order)])
    rhs = g * s ** order
    a = np.hstack([num, den]) * weight[:, None]
    b = rhs * weight
    coef, *_ = np.linalg.lstsq(np.vstack([a.real, a.imag]), np.concatenate([b.real, b.imag]),
                               rcond=None)
    den_coef = np.concatenate([coef[order + 1:], [1.0]])
    roots = np.roots(den_coef[::-1]) * wc
    lo, hi = w[0], w[-1]
    good = [r for r in roots if r.imag > 0 and lo <= abs(r) <= hi and -r.real / abs(r) < 0.5
            and r.real < 0]
    good.sort(key=lambda r: abs(r))
    if len(good) < n_modes:
        return None
    return good


def peak_poles(w, g, n_modes):
    """Starting poles from the N most prominent peaks of |g| and their half-power widths.

    Parameters
    ----------
    w : ndarray, shape (n,)
        Lines, rad/s.
    g : ndarray of complex, shape (n,)
        The receptance-like FRF.
    n_modes : int
        N.

    Returns
    -------
    list of complex or None
        One pole per peak (rad/s), None where |g| has fewer than N peaks.
    """
    mag = np.abs(g)
    from scipy.signal import find_peaks  # lazily: scipy.signal's import is heavy

    peaks, props = find_peaks(mag, prominence=0)
    if peaks.size < n_modes:
        return None
    keep = np.sort(peaks[np.argsort(props["prominences"])[::-1][:n_modes]])
    poles = []
    for k in keep:
        lo, hi = half_power_bounds(mag, k)
        zeta = max((w[hi] - w[lo]) / (2 * w[k]), 1e-4)
        poles.append(pole_rad_s(w[k], zeta))
    return poles


def term_names(terms) -> str:
    """Residual terms in words, for notes.

    Parameters
    ----------
    terms : sequence of (str, int)
        (side, power) pairs, side ``upper`` or ``lower``.

    Returns
    -------
    str
        ``"(j w / w_max)^4, (w_min / j w)^4"`` and so on.
    """
    return ", ".join(f"(j w / w_max)^{p}" if side == "upper" else f"(w_min / j w)^{p}"
                     for side, p in terms)


def residual_term(s: np.ndarray, side: str, power: int, w_max: float,
                  w_min: float) -> np.ndarray:
    """A residual term beyond R0, U2 and R2 at s = j omega.

    Parameters
    ----------
    s : ndarray of complex
        j omega, rad/s.
    side : {"upper", "lower"}
        Upper (s / w_max)^power or lower (w_min / s)^power.
    power : int
        The power.
    w_max, w_min : float
        The fit's scales: the band's highest and lowest line, rad/s.

    Returns
    -------
    ndarray of complex
        The term's column.
    """
    return (s / w_max) ** power if side == "upper" else (w_min / s) ** power


def _residual_columns(w: np.ndarray, terms) -> np.ndarray:
    """Complex residual columns, shape (n, 3 + len(terms)): R0, R2 / (j w)^2, U2 (j w / w_max)^2,
    then each extra term (:func:`residual_term`)."""
    s = 1j * w
    cols = [np.ones_like(s), 1 / s ** 2, s ** 2 / np.max(w) ** 2]
    cols += [residual_term(s, side, p, np.max(w), np.min(w)) for side, p in terms]
    return np.stack(cols, axis=1)


def _model(x: np.ndarray, s: np.ndarray, nm: int, rc: np.ndarray) -> np.ndarray:
    """A/(s - lam) + A*/(s - lam*) per mode, A = a + j b, plus the residual columns `rc`."""
    fn, zeta, c = x[:nm], x[nm:2 * nm], x[2 * nm:]
    out = rc @ (c[2 * nm::2] + 1j * c[2 * nm + 1::2])
    for r in range(nm):
        wn = 2 * np.pi * fn[r]
        lam = complex(pole_rad_s(wn, zeta[r]))
        a = complex(c[2 * r], c[2 * r + 1])
        out = out + a / (s - lam) + a.conjugate() / (s - lam.conjugate())
    return out


def solve(w, g, weight, x0, nm: int, terms, nfev: int):
    """Weighted nonlinear least squares of the modes and residuals from `x0`.

    Levenberg-Marquardt with the analytic Jacobian, then the bounded trust region where LM fails
    or leaves the bounds (frequencies within half and twice the band, 1e-7 < zeta < 0.9).

    Parameters
    ----------
    w : ndarray, shape (n,)
        Lines, rad/s.
    g : ndarray of complex, shape (n,)
        The receptance-like FRF on them.
    weight : ndarray, shape (n,)
        Inverse line noise.
    x0 : ndarray
        Starting parameters (see the module's parameter vector).
    nm : int
        Modes N.
    terms : sequence of (str, int)
        Further residual terms (:func:`residual_term`).
    nfev : int
        Most function evaluations.

    Returns
    -------
    scipy.optimize.OptimizeResult
        ``x``, the weighted residuals ``fun`` (real parts, then imaginary) and ``jac``.
    """
    s = 1j * w
    rc = _residual_columns(w, terms)
    k0 = 4 * nm

    def resid(x):
        e = (_model(x, s, nm, rc) - g) * weight
        return np.concatenate([e.real, e.imag])

    def jac(x):
        # analytic: a mode's term is A/(s - lam) + A*/(s - lam*), A = a + j b
        fn, zeta, c = x[:nm], x[nm:2 * nm], x[2 * nm:]
        out = np.empty((w.size, x.size), dtype=complex)
        for r in range(nm):
            wn = 2 * np.pi * fn[r]
            root = np.sqrt(1 - zeta[r] ** 2)
            lam = -zeta[r] * wn + 1j * wn * root
            p, q = 1 / (s - lam), 1 / (s - np.conj(lam))
            a = c[2 * r] + 1j * c[2 * r + 1]
            dl_dfn = 2 * np.pi * (-zeta[r] + 1j * root)
            dl_dz = wn * (-1 - 1j * zeta[r] / root)
            out[:, r] = a * p ** 2 * dl_dfn + np.conj(a) * q ** 2 * np.conj(dl_dfn)
            out[:, nm + r] = a * p ** 2 * dl_dz + np.conj(a) * q ** 2 * np.conj(dl_dz)
            out[:, 2 * nm + 2 * r] = p + q
            out[:, 2 * nm + 2 * r + 1] = 1j * (p - q)
        out[:, k0::2] = rc
        out[:, k0 + 1::2] = 1j * rc
        out *= weight[:, None]
        return np.concatenate([out.real, out.imag])

    lo = np.concatenate([np.full(nm, w[0] / (2 * np.pi) * 0.5), np.full(nm, 1e-7),
                         np.full(x0.size - 2 * nm, -np.inf)])
    hi = np.concatenate([np.full(nm, w[-1] / (2 * np.pi) * 2), np.full(nm, 0.9),
                         np.full(x0.size - 2 * nm, np.inf)])
    x0 = np.clip(x0, lo + 1e-12, hi - 1e-12)
    # Levenberg-Marquardt (MINPACK): unbounded, several times faster than the bounded trust
    # region here; a solution outside the bounds is refused below, then retried with them.
    # the unbounded steps may try zeta > 1 (a complex root): NaN residuals, which LM rejects
    with np.errstate(invalid="ignore", divide="ignore", over="ignore"):
        sol = least_squares(resid, x0, jac=jac, method="lm", x_scale="jac", xtol=1e-12,
                            ftol=1e-12, gtol=1e-12, max_nfev=nfev)
        if not (sol.success and np.all(sol.x >= lo) and np.all(sol.x <= hi)):
            sol = least_squares(resid, x0, jac=jac, bounds=(lo, hi), x_scale="jac", xtol=1e-12,
                                ftol=1e-12, gtol=1e-12, max_nfev=nfev)
    return sol


def _quadratic(gram: np.ndarray, grad: np.ndarray) -> float:
    """g' G^-1 g for a Gram matrix G, on its diagonal-scaled form (the Jacobian's columns differ
    by orders of magnitude); least squares where it is singular."""
    d = np.sqrt(np.maximum(np.diag(gram), 1e-300))
    gs, vs = gram / np.outer(d, d), grad / d
    try:
        return float(vs @ np.linalg.solve(gs, vs))
    except np.linalg.LinAlgError:
        return float(vs @ np.linalg.lstsq(gs, vs, rcond=None)[0])


def score_test(w: np.ndarray, weight: np.ndarray, sol, candidates) -> list[float]:
    """F statistic of each candidate residual term at a solution without it.

    A score test: the cost that the term's two real parameters would remove with the model's own
    parameters free, over the residual variance, from the normal equations of the Jacobian
    bordered by the candidates' columns (small Gram matrices: a fraction of the fit's own cost).

    Parameters
    ----------
    w : ndarray, shape (n,)
        Lines, rad/s.
    weight : ndarray, shape (n,)
        Inverse line noise.
    sol : scipy.optimize.OptimizeResult
        The fit without the candidates (:func:`solve`).
    candidates : sequence of (str, int)
        (side, power) of each candidate term (even powers).

    Returns
    -------
    list of float
        F(2, 2n - p - 2) statistic per candidate.
    """
    n = w.size
    jac, fun = sol.jac, sol.fun
    base_gram = jac.T @ jac
    base_grad = jac.T @ fun
    base = _quadratic(base_gram, base_grad)
    cost = float(fun @ fun)
    dof = 2 * n - sol.x.size - 2
    out = []
    for side, power in candidates:
        # an even power of j omega is real, so the term's two columns are the real column on
        # the real lines and on the imaginary ones
        col = residual_term(1j * w, side, power, np.max(w), np.min(w)).real * weight
        cj = np.vstack([col @ jac[:n], col @ jac[n:]])            # (2, p)
        gram = np.block([[base_gram, cj.T], [cj, np.eye(2) * float(col @ col)]])
        grad = np.concatenate([base_grad, [col @ fun[:n], col @ fun[n:]]])
        drop = _quadratic(gram, grad) - base
        out.append((drop / 2) / max((cost - drop) / dof, 1e-300))
    return out


def model_frf(freq_hz: np.ndarray, modes: list[dict], residuals: dict, motion_order: int) -> np.ndarray:
    """The fitted model on `freq_hz`, in the form of the fitted FRF.

    Parameters
    ----------
    freq_hz : ndarray, shape (n,)
        Lines, Hz.
    modes : list of dict
        ``{"fn_hz", "zeta", "modal_constant": [re, im]}`` per mode (the JSON of ``pipeline
        damping --method fit``).
    residuals : dict
        ``{"residual_upper", "residual_upper_2", "residual_lower"}`` as [re, im] pairs and
        ``"omega_scale_rad_s"``; where the fit added terms for a mode leaking in,
        ``"residual_terms"`` (``{"side", "power", "value"}`` each) and ``"omega_min_rad_s"``.
    motion_order : int
        0 receptance-like, 1 mobility, 2 accelerance (the model is receptance-like inside).

    Returns
    -------
    ndarray of complex, shape (n,)
        The model, in the FRF's unit.
    """
    w = 2 * np.pi * np.asarray(freq_hz, dtype=float)
    s = 1j * w
    g = np.zeros(w.size, dtype=complex)
    for m in modes:
        wn = 2 * np.pi * m["fn_hz"]
        lam = -m["zeta"] * wn + 1j * wn * np.sqrt(1 - m["zeta"] ** 2)
        a = complex(*m["modal_constant"])
        g += a / (s - lam) + np.conj(a) / (s - np.conj(lam))
    r0, u2, r2 = (complex(*residuals[k]) for k in ("residual_upper", "residual_upper_2",
                                                    "residual_lower"))
    g += r0 + u2 * s ** 2 / residuals["omega_scale_rad_s"] ** 2 + r2 / s ** 2
    for t in residuals.get("residual_terms", ()):
        g += complex(*t["value"]) * residual_term(s, t["side"], t["power"],
                                          residuals["omega_scale_rad_s"],
                                          residuals.get("omega_min_rad_s", np.nan))
    return g * s ** motion_order
