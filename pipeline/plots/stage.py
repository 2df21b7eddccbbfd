"""The figure of a stage's result (``--plot``, and the generic report's figure per
recording): the decay with its fit, and dispatch to each method's figure; and a campaign's
trend over its recordings."""

from __future__ import annotations

import numpy as np
from matplotlib.figure import Figure

from pipeline.errors import InputError
from pipeline.records import TimeRecord
from pipeline.plots.base import STYLES, _axes, _finish, _layout, _legend
from pipeline.plots.frf import bode, methods, ratio, real_part


def decay(recs: list[tuple[TimeRecord, str, dict | None]], *, axes=None, title: str = ""):
    """Free decays (one panel per record), with the fitted envelope A exp(-zeta omega t) and the
    decay's onset marked where a decrement result is given ({"zeta", "fn_hz", "onset_s",
    "amplitude"} and optionally "start_s", where the envelope's amplitude was fitted).

    Parameters
    ----------
    recs : list of (TimeRecord, str, dict or None)
        Record, label and the decrement fit to draw (:func:`decay_fit`) or None.
    axes : sequence of Axes, optional
        Axes to draw on.
    title : str
        The figure's title.

    Returns
    -------
    Figure
        The figure drawn on.
    """
    fig, axs = _axes(axes, len(recs))
    zooms = []  # each panel's zoomed time span (or None) and where its record ends
    for ax, (rec, cond, fit) in zip(axs, recs):
        x = rec.values - np.median(rec.values)
        ax.plot(rec.time_s, x, linewidth=0.6, **STYLES.get(cond, {}), label=cond)
        if fit:
            t = rec.time_s[rec.time_s >= fit.get("start_s", fit["onset_s"])]
            env = fit["amplitude"] * np.exp(-fit["zeta"] * 2 * np.pi * fit["fn_hz"] *
                                           (t - t[0]))
            ax.plot(t, env, "k:", linewidth=0.9, label=f"envelope, zeta = {fit['zeta']:.4f}")
            ax.plot(t, -env, "k:", linewidth=0.9)
            ax.axvline(fit["onset_s"], color="0.4", linewidth=0.8, linestyle="--",
                       label=f"decay onset, t = {fit['onset_s']:.3g} s")
        zooms.append((_zoom(rec, fit) if fit else None, f"{rec.time_s[-1]:.4g} s"))
        ax.set_ylabel(f"{rec.channel.name} ({rec.unit})")
        _legend(ax)
    note = ""
    if all(z is not None for z, _ in zooms):  # the panels share their time axis
        for ax, (z, _) in zip(axs, zooms):
            ax.set_xlim(min(z[0] for z, _ in zooms), max(z[1] for z, _ in zooms))
        note = ("; zoomed on the cycles the decrement used (the record runs to "
                f"{', '.join(dict.fromkeys(end for _, end in zooms))})")
    axs[-1].set_xlabel("time (s)" + note)
    return _finish(fig, axes is None, axs[0], title)


def decay_by_amplitude(rec: TimeRecord, fit: dict | None, dependence: dict, *, title: str = ""):
    """A free decay (with its decrement's envelope where there is one) above its zeta over
    amplitude: each bin's zeta with its 95 % interval at the bin's amplitude (log axis), its
    span as a horizontal bar.

    Parameters
    ----------
    rec : TimeRecord
        The decay.
    fit : dict or None
        The decrement to draw (:func:`decay_fit`).
    dependence : dict
        The ``amplitude_dependence`` of the stage's result.
    title : str
        The figure's title.

    Returns
    -------
    Figure
        The figure drawn on.
    """
    fig = Figure(figsize=(8.0, 6.0))
    ax_d, ax_z = fig.subplots(2, 1)
    decay([(rec, rec.channel.name, fit)], axes=[ax_d])
    bins = dependence["bins"]
    a = np.array([b["amplitude"] for b in bins])
    z = np.array([b["zeta"] for b in bins])
    lo, hi = (np.array([b["zeta_ci95"][i] for b in bins]) for i in (0, 1))
    span = np.array([b["amplitude_span"] for b in bins]).T
    ax_z.errorbar(a, z, yerr=[z - lo, hi - z], xerr=[a - span[0], span[1] - a], fmt="o",
                  color="C0", capsize=2, linewidth=0.9,
                  label="zeta of each amplitude bin, 95 % interval")
    ax_z.set_xscale("log")
    ax_z.set_xlabel(f"amplitude ({dependence['unit']})")
    ax_z.set_ylabel("damping ratio")
    ax_z.plot([], [], " ", label="changes with amplitude" if dependence["varies"] else
              "no change beyond the intervals")
    _legend(ax_z)
    return _finish(fig, True, ax_d, title, hspace=0.45)


#: A decay is drawn zoomed on the cycles its decrement used where they span less than this
#: share of the record (a 50 s record whose decay is over in 6 s shows its envelope).
ZOOM_SHARE = 0.5


def _zoom(rec: TimeRecord, fit: dict) -> tuple[float, float] | None:
    """The time span of a decay's figure: from the record's start to a quarter past the end of
    the cycles the decrement used (`fit`'s ``end_s``), where that is under ZOOM_SHARE of it."""
    t0, t1 = float(rec.time_s[0]), float(rec.time_s[-1])
    end = fit.get("end_s")
    if end is None or end - t0 >= ZOOM_SHARE * (t1 - t0):
        return None
    return t0, min(t1, end + 0.25 * (end - fit["onset_s"]))


def k31_curves(freq_hz: np.ndarray, params: dict, k31: float) -> dict[str, np.ndarray]:
    """The sensor model's ratio at the nominal and at the fitted k31 (Eqs. 4-3, 4-6), labelled.

    Parameters
    ----------
    freq_hz : ndarray
        Lines, Hz.
    params : dict
        Sensor parameters.
    k31 : float
        The fitted k31.

    Returns
    -------
    dict of str to ndarray
        Label -> complex ratio Va/Vf.
    """
    from pipeline.sensor import ratio_model

    return {f"model, k31 = {100 * params['k31_nominal']:.0f} % (nominal)":
            ratio_model(freq_hz, params, params["k31_nominal"]),
            f"model, k31 = {100 * k31:.2f} % (fitted)": ratio_model(freq_hz, params, k31)}


def decay_fit(result: dict) -> dict:
    """What :func:`decay` draws of a decrement `result` (its JSON): the first mode's zeta, fn and
    onset, and the envelope's amplitude where the cross-check's sine fit starts.

    Parameters
    ----------
    result : dict
        A log-decrement JSON object.

    Returns
    -------
    dict
        ``{"zeta", "fn_hz", "onset_s", "amplitude", "start_s"[, "end_s"]}`` (``end_s``: the
        end of the cycles the decrement used).
    """
    mode, sine = result["modes"][0], result["cross_checks"]["sine_fit"]
    out = {"zeta": mode["zeta"], "fn_hz": mode["fn_hz"], "onset_s": mode["onset_s"],
           "start_s": sine["start_s"], "amplitude": sine["amplitude"]}
    if mode.get("n_cycles") and mode.get("fd_hz"):
        out["end_s"] = mode["onset_s"] + mode["n_cycles"] / mode["fd_hz"]
    return out


def stage_figure(record, result: dict, *, params: dict | None = None, title: str = ""):
    """The figure of one stage's `result` on its `record` (``--plot``), drawn as the report draws
    that method's figures: every method's zeta with its interval (compare); an FRF with the
    fitted model and its residual (fit), Re H with the two
    extrema marked (real-part), an FRF with the found modes marked (modes); a free decay with the
    decrement's envelope and its onset; a ratio against the sensor model at the nominal and the
    fitted k31 (k31, with `params`).

    Parameters
    ----------
    record : FRFRecord or TimeRecord
        The recording.
    result : dict
        The stage's JSON object.
    params : dict, optional
        Sensor parameters (k31).
    title : str
        The figure's title.

    Returns
    -------
    Figure
        The figure drawn on.

    Raises
    ------
    InputError
        A result this figure cannot show.
    """
    method = result.get("method")
    if method == "compare":
        return methods(record, result, title=title)
    if isinstance(record, TimeRecord):
        fit = None
        if method == "log-decrement" and result.get("modes"):
            fit = decay_fit(result)
        if "amplitude_dependence" in result:
            return decay_by_amplitude(record, fit, result["amplitude_dependence"], title=title)
        return decay([(record, record.channel.name, fit)], title=title)
    if method == "k31":
        return ratio(record, k31_curves(record.freq_hz, params, result["k31"]), title=title)
    band = result.get("band_hz")
    frf = record.band(*band) if band else record
    name = frf.response.name or "H"
    models, marks = None, None
    if method == "fit":
        from pipeline.damping.tfmodel import model_frf

        models = {name: model_frf(frf.freq_hz, result["modes"], result, result["motion_order"])}
    elif method == "real-part":
        return real_part(frf, [(m["f_a_hz"], m["f_b_hz"]) for m in result["modes"]],
                         title=title)
    elif method == "modes":
        marks = {name: tuple(m["fn_hz"] for m in result["modes"])}
    return bode([(frf, name)], models=models, marks=marks, title=title)




#: The stage method each estimator's result stands for (:func:`plot_result`).
RESULT_METHODS = {"FitResult": "fit", "RealPartResult": "real-part",
                  "HalfPowerResult": "half-power", "DecayResult": "log-decrement",
                  "SineFitResult": "sine-fit", "Comparison": "compare", "K31Result": "k31"}


def plot_result(record, result, *, params: dict | None = None, title: str = ""):
    """The figure of an estimator's `result` on its `record`, as ``--plot`` and the report draw it
    (:func:`stage_figure`), from the result object a notebook has.

    Parameters
    ----------
    record : FRFRecord or TimeRecord
        The recording.
    result : FitResult, RealPartResult, HalfPowerResult, DecayResult, SineFitResult, \
Comparison, K31Result or dict
        The estimate (a stage's JSON object as it is).
    params : dict, optional
        Sensor parameters (k31).
    title : str
        The figure's title.

    Returns
    -------
    Figure
        The figure drawn on.

    Raises
    ------
    InputError
        A result this figure cannot show.

    Examples
    --------
    >>> from pipeline import read_frf, fit_modes, plot_result
    >>> frf = read_frf("raw/5.2/mode2_uncontrolled.uff")
    >>> fig = plot_result(frf, fit_modes(frf, (6.8, 8.2), 1))
    >>> [line.get_label() for line in fig.axes[0].get_lines()][:2]
    ['FILM2 (node 2) (measured)', 'FILM2 (node 2) (fitted model)']
    """
    if not isinstance(result, dict):
        name = type(result).__name__
        if name not in RESULT_METHODS:
            raise InputError(f"a {name} is not a result plot_result draws; it draws "
                             f"{', '.join(RESULT_METHODS)}")
        result = {"method": RESULT_METHODS[name], **result.to_dict()}
    return stage_figure(record, result, params=params, title=title)


#: Past this many points (recordings, or bins of them) a trend's points, intervals and bands are
#: rasterized inside the SVG (one image of the data in the vector figure, its axes and labels
#: still vector): a vector trend of 2,000 bins is an SVG of 1.5 MB, which the report embeds and a
#: browser redraws at every scroll.
RASTER_POINTS = 500


def campaign_trend(groups: list[dict], *, axes=None, title: str = ""):
    """The natural frequency and the damping ratio of every recording of a campaign, in
    campaign order, with their 95 % intervals: a monitoring campaign's trend, one series per
    method and mode.

    Parameters
    ----------
    groups : list of dict
        One series each: ``label`` (str), ``index`` (ndarray of int, the recordings' positions
        in the campaign), ``fn_hz``, ``fn_lo_hz``, ``fn_hi_hz``, ``zeta``, ``zeta_lo``,
        ``zeta_hi`` (ndarray, shape like ``index``; NaN where the method gives no interval);
        where binned, ``width`` (recordings per bin, more than 1), ``n`` (recordings), the bins'
        means as the values, the range of their intervals as ``*_lo``/``*_hi`` and the range of
        their values as ``fn_min_hz``, ``fn_max_hz``, ``zeta_min``, ``zeta_max``; optionally
        ``fn_band_hz`` and ``zeta_band`` (ndarray, shape (n, 2): lo, hi at each point), a
        band of normal variation drawn dotted.
    axes : sequence of two Axes, optional
        Where to draw (f_n above, zeta below).
    title : str
        The figure's title.

    Returns
    -------
    Figure
        The figure.
    """
    fig, (ax_f, ax_z) = _axes(axes, 2)
    for k, g in enumerate(groups):
        colour = f"C{k % 10}"
        dense = g["index"].size > RASTER_POINTS
        width = g.get("width", 1)
        x = g["index"] + (width - 1) / 2  # a bin's middle
        label = (f"{g['label']} ({g['n']}, means of {width})" if width > 1 else
                 f"{g['label']} ({g['index'].size})")
        for ax, q, unit in ((ax_f, "fn", "_hz"), (ax_z, "zeta", "")):
            v, lo, hi = g[f"{q}{unit}"], g[f"{q}_lo{unit}"], g[f"{q}_hi{unit}"]
            has = np.isfinite(lo) & np.isfinite(hi)
            ax.vlines(x[has], lo[has], hi[has], color=colour, alpha=0.4, linewidth=0.8,
                      rasterized=dense)
            if width > 1:  # each point a bin's mean: the range of its values as a band
                ax.fill_between(x, g[f"{q}_min{unit}"], g[f"{q}_max{unit}"], step="mid",
                                color=colour, alpha=0.35, linewidth=0, rasterized=dense)
            ax.plot(x, v, ".", color=colour, markersize=2 if dense or width > 1 else 4,
                    label=label, rasterized=dense)
            band = g.get("fn_band_hz" if q == "fn" else "zeta_band")  # (lo, hi) per point
            if band is not None:
                for edge in np.asarray(band, dtype=float).T:
                    ax.plot(x, edge, color=colour, linestyle=":", linewidth=0.9)
    ax_f.set_ylabel("f_n (Hz)")
    ax_z.set_ylabel("zeta")
    ax_z.set_xlabel("recording (campaign order)")
    if title:
        ax_f.set_title(title)
    if groups:
        _legend(ax_f)
    _layout(fig, axes is None, title=bool(title))
    return fig
