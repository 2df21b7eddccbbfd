"""Figures of FRFs and spectra: magnitude and phase with fitted models and residuals, the
real part, ratios against the sensor model, the simulated responses, the gain sweep, every
method's damping."""

from __future__ import annotations

import numpy as np

from pipeline.records import FRFRecord, TimeRecord
from pipeline.plots.base import STYLES, _axes, _finish, _layout, _legend, _one, _phase_deg


def bode(frfs: list[tuple[FRFRecord, str]], *, models: dict[str, np.ndarray] | None = None,
         marks: dict[str, tuple[float, ...]] | None = None, axes=None, title: str = ""):
    """Magnitude and phase of FRFs, one line per (record, condition).

    Optional fitted models are drawn with a third panel of the residual |H - model|, and marked
    frequencies as vertical lines (real-part extrema, found modes).

    Parameters
    ----------
    frfs : list of (FRFRecord, str)
        The FRFs and their conditions (legend labels).
    models : dict of str to ndarray, optional
        A complex model on each record's lines, by condition.
    marks : dict of str to tuple of float, optional
        Frequencies to mark (Hz), by label.
    axes : sequence of Axes, optional
        Axes to draw on (a new figure by default).
    title : str
        The figure's title.

    Returns
    -------
    Figure
        The figure drawn on.
    """
    fig, panels = _axes(axes, 3 if models else 2)
    ax_m, ax_p = panels[:2]
    for frf, cond in frfs:
        st = STYLES.get(cond, {})
        ax_m.semilogy(frf.freq_hz, np.abs(frf.h), label=f"{cond} (measured)", **st)
        ax_p.plot(frf.freq_hz, _phase_deg(frf.h), **st)
        if models and cond in models:
            ax_m.semilogy(frf.freq_hz, np.abs(models[cond]), color="k", linewidth=0.7,
                          linestyle=":", label=f"{cond} (fitted model)")
            ax_p.plot(frf.freq_hz, _phase_deg(models[cond]), color="k", linewidth=0.7,
                      linestyle=":")
            panels[2].semilogy(frf.freq_hz, np.abs(frf.h - models[cond]), label=cond, **st)
        if marks and cond in marks:
            for f0 in marks[cond]:
                ax_m.axvline(f0, color=st.get("color", "k"), linewidth=0.6, alpha=0.6)
    ax_m.set_ylabel(f"|H| ({frfs[0][0].unit})")
    ax_p.set_ylabel("phase (deg)")
    if models:
        panels[2].set_ylabel(f"|H - model| ({frfs[0][0].unit})")
    panels[-1].set_xlabel("frequency (Hz)")
    _legend(ax_m)
    return _finish(fig, axes is None, ax_m, title)


def real_part(frf: FRFRecord, extrema: list[tuple[float, float]], *, axes=None,
              title: str = ""):
    """The real part of an FRF with the extrema (f_a, f_b) of each mode marked, and |H| below.

    A mobility is divided by j omega first, as the real-part method reads it.

    Parameters
    ----------
    frf : FRFRecord
        The band the method read.
    extrema : list of (float, float)
        Per mode, the frequencies of the two extrema of Re H (Hz), Eq. (5-1)'s omega_a, omega_b.
    axes : sequence of Axes, optional
        Axes to draw on (a new figure by default).
    title : str
        The figure's title.

    Returns
    -------
    Figure
        The figure drawn on.
    """
    fig, (ax_r, ax_m) = _axes(axes, 2)
    w = 2 * np.pi * frf.freq_hz
    h = frf.h / (1j * w) if frf.motion_order == 1 else frf.h
    ax_r.plot(frf.freq_hz, h.real, color="C0", label="Re H (measured)")
    ax_m.semilogy(frf.freq_hz, np.abs(frf.h), color="C0")
    for k, pair in enumerate(extrema):
        for f0, name, marker in zip(pair, ("f_a", "f_b"), ("v", "^")):
            y = np.interp(f0, frf.freq_hz, h.real)
            ax_r.plot([f0], [y], marker, color=f"C{k + 1}", linestyle="none",
                      label=f"{name} = {f0:.5g} Hz" + (f" (mode {k + 1})" if len(extrema) > 1
                                                       else ""))
            ax_m.axvline(f0, color=f"C{k + 1}", linewidth=0.6, alpha=0.6)
    ax_r.set_ylabel("Re H" + (" / (j omega)" if frf.motion_order == 1 else "") +
                    f" ({frf.unit}{' s' if frf.motion_order == 1 else ''})")
    ax_m.set_ylabel(f"|H| ({frf.unit})")
    ax_m.set_xlabel("frequency (Hz)")
    _legend(ax_r)
    return _finish(fig, axes is None, ax_r, title)


def responses(freq_hz: np.ndarray, curves: dict[str, np.ndarray], *, axes=None, title: str = "",
              ylabel: str = "|film / torque| (V/(N m))"):
    """Magnitude and phase of simulated transfer functions.

    Parameters
    ----------
    freq_hz : ndarray, shape (n,)
        Lines, Hz.
    curves : dict of str to ndarray
        Label -> complex response on the lines.
    axes : sequence of Axes, optional
        Axes to draw on (a new figure by default).
    title : str
        The figure's title.
    ylabel : str
        The quantity and its unit (the film sensor's volts over the disturbance's N m).

    Returns
    -------
    Figure
        The figure drawn on.
    """
    fig, (ax_m, ax_p) = _axes(axes, 2)
    for k, (label, h) in enumerate(curves.items()):
        st = {"color": f"C{3 * k}", "linestyle": "-" if k == 0 else "--"}
        ax_m.loglog(freq_hz, np.abs(h), label=label, **st)
        ax_p.semilogx(freq_hz, _phase_deg(h), **st)
    ax_m.set_ylabel(ylabel)
    ax_p.set_ylabel("phase (deg)")
    ax_p.set_xlabel("frequency (Hz)")
    _legend(ax_m)
    return _finish(fig, axes is None, ax_m, title, left=0.13)


def gain_sweep(gains: np.ndarray, zeta: np.ndarray, measured: list[float], *, ax=None):
    """Predicted damping of each mode against the controller gain factor (log-log).

    Parameters
    ----------
    gains : ndarray, shape (m,)
        Gain factors on the printed gains.
    zeta : ndarray, shape (m, N)
        Predicted damping ratio of each mode.
    measured : list of float
        Measured controlled damping per mode (dotted lines).
    ax : Axes, optional
        The axes to draw on.

    Returns
    -------
    Figure
        The figure drawn on.
    """
    fig, ax, mine = _one(ax)
    for r in range(zeta.shape[1]):
        ax.loglog(gains, zeta[:, r], color=f"C{r}", label=f"mode {r + 1}")
        ax.axhline(measured[r], color=f"C{r}", linestyle=":", linewidth=0.8)
    ax.set_xlabel("gain / printed gain")
    ax.set_ylabel("predicted damping ratio")
    _legend(ax)
    _layout(fig, mine, bottom=0.12)
    return fig


def ratio(frf: FRFRecord, curves: dict[str, np.ndarray], *, axes=None, title: str = ""):
    """A measured ratio FRF (magnitude in dB, phase, coherence) against model curves.

    Parameters
    ----------
    frf : FRFRecord
        The ratio FRF (V/V).
    curves : dict of str to ndarray
        Label -> complex model on the FRF's lines.
    axes : sequence of Axes, optional
        Axes to draw on (a new figure by default).
    title : str
        The figure's title.

    Returns
    -------
    Figure
        The figure drawn on.
    """
    fig, (ax_m, ax_p, ax_c) = _axes(axes, 3)
    ax_m.plot(frf.freq_hz, 20 * np.log10(np.abs(frf.h)), color="C0", label="measured")
    ax_p.plot(frf.freq_hz, _phase_deg(frf.h), color="C0")
    for k, (label, h) in enumerate(curves.items()):
        st = {"color": f"C{k + 1}", "linestyle": "--" if k == 0 else ":"}
        ax_m.plot(frf.freq_hz, 20 * np.log10(np.abs(h)), label=label, **st)
        ax_p.plot(frf.freq_hz, _phase_deg(h), **st)
    if frf.coherence is not None:
        ax_c.plot(frf.freq_hz, frf.coherence, color="0.3")
    ax_m.set_ylabel(f"|Va/Vf| (dB re 1 {frf.unit})")
    ax_p.set_ylabel("phase (deg)")
    ax_c.set_ylabel("coherence")
    ax_c.set_ylim(0, 1.05)
    ax_c.set_xlabel("frequency (Hz)")
    _legend(ax_m)
    return _finish(fig, axes is None, ax_m, title)


def spectra(freq_hz: np.ndarray, panels: list[tuple[str, dict[str, np.ndarray]]], *, axes=None,
            title: str = ""):
    """Autospectra in dB re 1 V RMS, one panel per channel (as Fig. 4-10).

    Parameters
    ----------
    freq_hz : ndarray, shape (n,)
        Lines, Hz.
    panels : list of (str, dict of str to ndarray)
        Per channel (film sensor on top, accelerometer below), label -> RMS volts per line.
    axes : sequence of Axes, optional
        Axes to draw on (a new figure by default).
    title : str
        The figure's title.

    Returns
    -------
    Figure
        The figure drawn on.
    """
    fig, axs = _axes(axes, len(panels))
    for ax, (ylabel, curves) in zip(np.atleast_1d(axs), panels):
        for k, (label, v) in enumerate(curves.items()):
            ax.plot(freq_hz, 20 * np.log10(np.maximum(np.asarray(v, dtype=float), 1e-300)),
                    color=f"C{k}", linestyle="-" if k == 0 else ":", label=label)
        ax.set_ylabel(ylabel)
        _legend(ax)
    np.atleast_1d(axs)[-1].set_xlabel("frequency (Hz)")
    return _finish(fig, axes is None, np.atleast_1d(axs)[0], title)


def dominance(freq_hz: np.ndarray, curves: dict[str, np.ndarray], *, ax=None, title: str = ""):
    """Structural over radiatively coupled film signal, dB, per run (0 dB: they are equal).

    Parameters
    ----------
    freq_hz : ndarray, shape (n,)
        Lines, Hz.
    curves : dict of str to ndarray
        Label -> ratio in dB on the lines.
    ax : Axes, optional
        The axes to draw on.
    title : str
        The figure's title.

    Returns
    -------
    Figure
        The figure drawn on.
    """
    mine = ax is None
    fig, (ax,) = _axes([ax] if ax is not None else None, 1)
    for k, (label, db) in enumerate(curves.items()):
        ax.plot(freq_hz, db, color=f"C{k}", label=label)
    ax.axhline(0.0, color="0.5", linewidth=0.8)
    ax.set_ylabel("structural / coupled (dB)")
    ax.set_xlabel("frequency (Hz)")
    _legend(ax)
    return _finish(fig, mine, ax, title, bottom=0.12)


def predicted_vs_measured(modes: list[int], damping: dict[str, list[float]],
                          freq_hz: dict[str, list[float]], *, axes=None, title: str = ""):
    """Per mode, damping ratios and natural frequencies of several sources.

    Damping on top (log scale), frequencies relative to the first series below (%): measured,
    finite elements, simulated closed loop.

    Parameters
    ----------
    modes : list of int
        Mode numbers.
    damping : dict of str to list of float
        Source -> damping ratio per mode.
    freq_hz : dict of str to list of float
        Source -> natural frequency per mode, Hz.
    axes : sequence of Axes, optional
        Axes to draw on (a new figure by default).
    title : str
        The figure's title.

    Returns
    -------
    Figure
        The figure drawn on.
    """
    fig, (ax_z, ax_f) = _axes(axes, 2)
    marks = "os^vD"
    n = max(len(damping), 1)
    for k, (label, z) in enumerate(damping.items()):
        x = np.asarray(modes, dtype=float) + 0.12 * (k - (n - 1) / 2)
        ax_z.semilogy(x, z, marks[k % len(marks)], color=f"C{k}", label=label, linestyle="none")
    ref = None
    for k, (label, f) in enumerate(freq_hz.items()):
        f = np.asarray(f, dtype=float)
        if ref is None:
            ref = f
        x = np.asarray(modes, dtype=float) + 0.12 * (k - (len(freq_hz) - 1) / 2)
        ax_f.plot(x, 100 * (f / ref - 1), marks[k % len(marks)], color=f"C{k}", label=label,
                  linestyle="none")
    ax_z.set_ylabel("damping ratio")
    ax_f.set_ylabel("frequency re measured (%)")
    ax_f.axhline(0.0, color="0.5", linewidth=0.8)
    ax_f.set_xticks(list(modes))
    ax_f.set_xlabel("mode")
    _legend(ax_z)
    _legend(ax_f)
    return _finish(fig, axes is None, ax_z, title)


def methods(record, result: dict, *, axes=None, title: str = ""):
    """Every damping estimate of one recording (``pipeline compare``'s `result`).

    The recording on top (|H| with each mode's frequency marked, or the decay), below each
    method's zeta with its 95 % interval per mode, in % of the mode's reference estimate (the
    first: the fit or the decrement); a hollow marker: the method gives no interval; a method that
    does not apply is left out.

    Parameters
    ----------
    record : FRFRecord or TimeRecord
        The recording.
    result : dict
        Its ``pipeline compare`` JSON object.
    axes : sequence of Axes, optional
        Axes to draw on (a new figure by default).
    title : str
        The figure's title.

    Returns
    -------
    Figure
        The figure drawn on.
    """
    fig, (ax_d, ax_z) = _axes(axes, 2, sharex=False)
    if isinstance(record, TimeRecord):
        ax_d.plot(record.time_s, record.values - np.median(record.values), color="C0",
                  linewidth=0.6)
        ax_d.set_xlabel("time (s)")
        ax_d.set_ylabel(f"{record.channel.name} ({record.unit})")
    else:
        bands = [e["band_hz"] for m in result["modes"] for e in m["estimates"] if e["band_hz"]]
        frf = record.band(min(b[0] for b in bands), max(b[1] for b in bands)) if bands else record
        ax_d.semilogy(frf.freq_hz, np.abs(frf.h), color="C0", label="measured")
        ax_d.set_xlabel("frequency (Hz)")
        ax_d.set_ylabel(f"|H| ({frf.unit})")
    names = list(dict.fromkeys(e["method"] for m in result["modes"] for e in m["estimates"]
                               if e["zeta"] is not None))
    n = len(result["modes"])
    for k, mode in enumerate(result["modes"]):
        color = f"C{k + 1}"
        if not isinstance(record, TimeRecord):
            ax_d.axvline(mode["fn_hz"], color=color, linewidth=0.8, alpha=0.7,
                         label=f"mode {k + 1}: {mode['fn_hz']:.5g} Hz")
        ref = mode["estimates"][0]
        for e in mode["estimates"]:
            if e["zeta"] is None:
                continue
            x = names.index(e["method"]) + 0.15 * (k - (n - 1) / 2)
            y = 100 * (e["zeta"] / ref["zeta"] - 1)
            ci = e["zeta_ci95"]
            if ci is None:
                ax_z.plot([x], [y], "o", mfc="none", color=color)
            else:
                lo, hi = (100 * (c / ref["zeta"] - 1) for c in ci)
                ax_z.errorbar([x], [y], yerr=[[y - lo], [hi - y]], fmt="o", color=color,
                              capsize=3)
        ax_z.plot([], [], "o", color=color,
                  label=f"mode {k + 1}, reference:\n{ref['method']} zeta = {ref['zeta']:.4g}")
    if any(e["zeta"] is not None and e["zeta_ci95"] is None for m in result["modes"]
           for e in m["estimates"]):
        ax_z.plot([], [], "o", mfc="none", color="0.3", label="no interval")
    ax_z.set_xticks(range(len(names)), names)
    ax_z.set_xlim(-0.5, len(names) - 0.5)
    ax_z.axhline(0.0, color="0.5", linewidth=0.8)
    ax_z.set_ylabel("zeta re the reference (%)")
    if not isinstance(record, TimeRecord):
        _legend(ax_d)
    _legend(ax_z)
    return _finish(fig, axes is None, ax_d, title, hspace=0.45)


