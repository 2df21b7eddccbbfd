"""Data reduction for vibration-control experiments on smart structures.

The reference case is J. E. Bailey's 1988 MIT S.M. thesis *Distributed Parameter Active
Vibration Control of Smart Structures*: beams with distributed PVF2 film sensors and actuators.
Stages are pure functions on the frozen records of :mod:`pipeline.records`; file I/O happens only
in :mod:`pipeline.io` (readers, and :mod:`pipeline.io.atomic` for every write).

What a stage does, in a notebook: read a file into a record (SI units, calibrated by its reader)
and call an estimator on it. Each name below is imported on first use, so ``import pipeline``
stays cheap; every function's docstring has an example.

=========================  =====================================================================
``read_frf``, ``read_time`` one FRF (with coherence) or time record from UFF 58/58b, CSV, LVM, MAT
``estimate_frfs``,         FRFs with coherence from force and response time records (H1, H2,
``FRFSettings``            Hv, impact hits, the local polynomial method)
``fit_modes``              modal fit of an FRF band: fn, zeta with 95 % intervals, residuals
``real_part_damping``      Eq. (5-1), the half-power real-part formula, with its interval
``half_power_damping``     half-power bandwidth of |H|
``log_decrement``          logarithmic decrement of a free decay (Kalman/RTS smoother)
``damping_by_amplitude``   zeta of a free decay over bins of its amplitude, and its trend
``decaying_sinusoid_fit``  maximum-likelihood decaying sinusoid of a free decay
``compare_frf``,           every applicable damping estimate beside the reference
``compare_decay``
``fit_k31``                the film's k31 against the sensor model of Chapter 4
``load_params``            a sensor parameter file (TOML, SI)
``cross_coupling``         actuator-to-sensor pickup separated from the structure (Section 4.3)
``read_deck``,             a NASTRAN bulk-data deck and its normal modes
``normal_modes``
``read_set``,              an FRF set (every FRF of the files) and its modal analysis: global
``modal_analysis``         poles, shapes with intervals, MAC
``oma_analysis``           output-only modal analysis of ambient response records (SSI-cov):
                           poles, shapes with intervals, MAC
``FRFRecord``,             the records (frozen dataclasses) and their channels
``TimeRecord``, ``Channel``
``load_results``           a campaign's ``results.csv`` as a pandas DataFrame, typed per column
``plot_result``            the figure of a record and its estimate, as ``--plot`` draws it
                           (``pipeline.plots`` has each figure of the report)
``InputError``             what every refusal raises (a ``ValueError``)
=========================  =====================================================================

Example
-------
>>> from pipeline import read_frf, fit_modes
>>> frf = read_frf("raw/5.2/mode2_uncontrolled.uff")
>>> mode = fit_modes(frf, (6.8, 8.2), 1).modes[0]
>>> print(f"{mode.fn_hz:.3f} Hz, zeta {mode.zeta:.5f}")
7.600 Hz, zeta 0.00146
"""

from __future__ import annotations

__version__ = "0.1.0"

#: The public names and the module each comes from (``(module, attribute)`` where they differ).
API = {"read_frf": "pipeline.io", "read_time": "pipeline.io", "read_record": "pipeline.io",
       "estimate_frfs": "pipeline.spectral", "FRFSettings": "pipeline.spectral",
       "fit_modes": "pipeline.damping.fit", "real_part_damping": "pipeline.damping.realpart",
       "half_power_damping": "pipeline.damping.halfpower",
       "log_decrement": "pipeline.damping.decay",
       "damping_by_amplitude": "pipeline.damping.by_amplitude",
       "decaying_sinusoid_fit": "pipeline.damping.sinefit", "compare_frf": "pipeline.compare",
       "compare_decay": "pipeline.compare", "fit_k31": "pipeline.k31",
       "load_params": "pipeline.sensor", "cross_coupling": "pipeline.coupling",
       "read_deck": ("pipeline.io.bdf", "read"), "normal_modes": "pipeline.fe",
       "read_set": "pipeline.modal.frfset", "modal_analysis": "pipeline.modal.analysis",
       "oma_analysis": "pipeline.modal.oma",
       "FRFRecord": "pipeline.records", "TimeRecord": "pipeline.records",
       "Channel": "pipeline.records", "InputError": "pipeline.errors",
       "load_results": ("pipeline.results", "load"),
       "plot_result": ("pipeline.plots.stage", "plot_result")}

__all__ = sorted(API)


def __getattr__(name: str):
    """Import a public name on first use (PEP 562)."""
    if name not in API:
        raise AttributeError(f"module 'pipeline' has no attribute {name!r}")
    import importlib

    module, attr = API[name] if isinstance(API[name], tuple) else (API[name], name)
    value = getattr(importlib.import_module(module), attr)
    globals()[name] = value
    return value


def __dir__() -> list[str]:
    return sorted(set(globals()) | set(API))
