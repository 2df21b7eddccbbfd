"""Universal File Format writers (through pyuff): FRFs and coherences as dataset 58 (ASCII or
binary 58b), time records as dataset 58, mode shapes as dataset 55.

What the lab writes its recordings with and ``pipeline modal --uff`` its shapes and synthesized
FRFs; :mod:`pipeline.io.uff` reads them (and what analyzers write) back.
"""

from __future__ import annotations

import signal
import threading
from pathlib import Path

import numpy as np
import pyuff

from pipeline.errors import InputError
from pipeline.records import Channel

#: Quantity -> (specific data type, units label) for the axes this module writes.
_WRITE_TYPES = {"displacement": (8, "m"), "velocity": (11, "m/s"), "acceleration": (12, "m/s^2"),
                "force": (13, "N"), "voltage": (1, "V"), "rotation": (1, "rad"),
                "dimensionless": (1, "1")}


def _ids(settings: dict[str, str]) -> dict[str, str]:
    out = {}
    for i in range(1, 6):
        text = settings.get(f"id{i}", "NONE") or "NONE"
        if len(text) > 80:
            raise InputError(f"ID line {i} is {len(text)} characters; UFF allows 80")
        out[f"id{i}"] = text
    return out


def settings_lines(words: dict[str, str], first: str) -> dict[str, str]:
    """ID lines 1-5 holding `first` on line 1 and `words` as ``key=value`` words on lines 2, 4
    and 5 (where :mod:`pipeline.io.uff` reads settings back; line 3 is the date).

    Parameters
    ----------
    words : dict of str to str
        Settings without spaces in keys or values.
    first : str
        Line 1, a description (cut to 80 characters).

    Returns
    -------
    dict of str to str
        ``id1``..``id5``.

    Raises
    ------
    InputError
        Words that do not fit three lines of 80 characters.
    """
    lines, line = [], ""
    for key, value in words.items():
        word = f"{key}={value}"
        if line and len(line) + 1 + len(word) > 80:
            lines.append(line)
            line = ""
        line = f"{line} {word}" if line else word
    lines.append(line)
    if len(lines) > 3 or any(len(t) > 80 for t in lines):
        raise InputError(f"the settings {' '.join(f'{k}={v}' for k, v in words.items())} do not "
                         "fit the UFF's three ID lines")
    lines += ["NONE"] * (3 - len(lines))
    return {"id1": first[:80], "id2": lines[0], "id3": "NONE", "id4": lines[1], "id5": lines[2]}


def _entity(name: str) -> str:
    return (name or "NONE")[:10]


def frf_datasets(freq_hz: np.ndarray, h: np.ndarray, coherence: np.ndarray | None, *,
                 response: Channel, reference: Channel, settings: dict[str, str],
                 binary: bool = False) -> list[dict]:
    """pyuff dataset-58 dictionaries for an FRF (function type 4) and its coherence (type 6).

    Lines must be evenly spaced with a minimum and increment that the header's E13.5 fields
    hold exactly; otherwise they are written as uneven abscissae.

    Parameters
    ----------
    freq_hz : ndarray, shape (n,)
        Lines, Hz.
    h : ndarray of complex, shape (n,)
        The FRF, SI.
    coherence : ndarray, shape (n,), or None
        Its coherence.
    response, reference : Channel
        The channels (their quantities give the specific data types).
    settings : dict of str to str
        ``id1``..``id5`` lines (80 characters at most).
    binary : bool
        Dataset 58b instead of ASCII 58.

    Returns
    -------
    list of dict
        The FRF's dataset, then the coherence's.

    Raises
    ------
    InputError
        An ID line longer than 80 characters.
    """
    freq_hz = np.asarray(freq_hz, dtype=float)
    x0, dx = float(f"{freq_hz[0]:.5e}"), float(f"{freq_hz[1] - freq_hz[0]:.5e}")
    rebuilt = x0 + dx * np.arange(freq_hz.size)
    even = bool(np.allclose(rebuilt, freq_hz, rtol=0, atol=1e-12 * freq_hz[-1]))
    common = dict(binary=int(binary), rsp_ent_name=_entity(response.name),
                  rsp_node=response.node or 1, rsp_dir=response.direction or 0,
                  ref_ent_name=_entity(reference.name), ref_node=reference.node or 1,
                  ref_dir=reference.direction or 0, abscissa_spacing=int(even),
                  abscissa_spec_data_type=18, abscissa_axis_units_lab="Hz", x=freq_hz,
                  **_ids(settings))
    num_t, num_l = _WRITE_TYPES[response.quantity]
    den_t, den_l = _WRITE_TYPES[reference.quantity]
    sets = [pyuff.prepare_58(func_type=4, data=np.asarray(h, dtype=complex),
                             ordinate_spec_data_type=num_t, ordinate_axis_units_lab=num_l,
                             orddenom_spec_data_type=den_t, orddenom_axis_units_lab=den_l,
                             **common)]
    if coherence is not None:
        sets.append(pyuff.prepare_58(func_type=6, data=np.asarray(coherence, dtype=float),
                                     ordinate_spec_data_type=1, ordinate_axis_units_lab="1",
                                     orddenom_spec_data_type=0, **common))
    return sets


def time_dataset(t0_s: float, dt_s: float, values: np.ndarray, *, channel: Channel,
                 settings: dict[str, str], binary: bool = True) -> dict:
    """A pyuff dataset-58 dictionary for an evenly sampled time response (function type 1).

    The header's E13.5 fields must hold `t0_s` and `dt_s` exactly (e.g. dt = 1/256 s).

    Parameters
    ----------
    t0_s : float
        Time of the first sample, s.
    dt_s : float
        Sample step, s.
    values : ndarray, shape (n,)
        The samples, SI.
    channel : Channel
        The channel (name, quantity, node, direction).
    settings : dict of str to str
        ``id1``..``id5`` lines.
    binary : bool
        Dataset 58b instead of ASCII 58.

    Returns
    -------
    dict
        The dataset.

    Raises
    ------
    InputError
        Where t0_s or dt_s does not fit the E13.5 field exactly.
    """
    for name, value in (("t0_s", t0_s), ("dt_s", dt_s)):
        if float(f"{value:.5e}") != value:
            raise InputError(f"{name}={value!r} does not fit the UFF header's E13.5 field exactly")
    n = np.asarray(values).size
    typ, label = _WRITE_TYPES[channel.quantity]
    return pyuff.prepare_58(
        binary=int(binary), func_type=1, rsp_ent_name=_entity(channel.name),
        rsp_node=channel.node or 1, rsp_dir=channel.direction or 0, ref_ent_name="NONE",
        ref_node=0, ref_dir=0, abscissa_spacing=1, abscissa_spec_data_type=17,
        abscissa_axis_units_lab="s", ordinate_spec_data_type=typ, ordinate_axis_units_lab=label,
        orddenom_spec_data_type=0, data=np.asarray(values, dtype=float),
        x=t0_s + dt_s * np.arange(n), **_ids(settings))


def mode_datasets(modes, *, settings: dict[str, str]) -> list[dict]:
    """pyuff dataset-55 dictionaries (data at nodes, complex eigenvalue, displacement) for the
    mode shapes of :class:`pipeline.modal.analysis.ModalMode` objects: one dataset per mode, the
    components at their nodes in the DOF of their direction (1-3 translations, 4-6 rotations; a
    scalar component in DOF 1), the pole as eigenvalue.

    Parameters
    ----------
    modes : sequence of ModalMode
        The modes (:class:`pipeline.modal.analysis.ModalMode`).
    settings : dict of str to str
        ``date`` for ID line 3.

    Returns
    -------
    list of dict
        One dataset 55 per mode.
    """
    out = []
    for k, mode in enumerate(modes, start=1):
        nodes = sorted({c.node if c.node is not None else i + 1 for i, c in enumerate(mode.shape)})
        rotations = any(abs(c.direction or 0) > 3 for c in mode.shape)
        r = np.zeros((6 if rotations else 3, len(nodes)), dtype=complex)
        for i, c in enumerate(mode.shape):
            node = c.node if c.node is not None else i + 1
            dof = abs(c.direction or 1) - 1
            sign = -1.0 if (c.direction or 1) < 0 else 1.0
            r[dof, nodes.index(node)] += sign * complex(c.re, c.im)
        wn = 2 * np.pi * mode.fn_hz
        eig = complex(-mode.zeta * wn, wn * np.sqrt(1 - mode.zeta ** 2))
        out.append(pyuff.prepare_55(
            model_type=1, analysis_type=3, data_ch=2, spec_data_type=8, data_type=5,
            n_data_per_node=r.shape[0], node_nums=np.asarray(nodes),
            load_case=1, mode_n=k, eig=eig, modal_a=0j, modal_b=0j,
            **{f"r{d + 1}": r[d] for d in range(r.shape[0])},
            id1=f"mode {k}: {mode.fn_hz:.6g} Hz, zeta {mode.zeta:.6g}", id2="pipeline modal",
            id3=settings.get("date", "NONE"), id4="NONE", id5="NONE"))
    return out


def write(path: Path, datasets: list[dict]) -> None:
    """Write pyuff dataset dictionaries to a new file at `path` (replacing any old one).

    pyuff's ``overwrite`` mode truncates a binary (58b) dataset's header, so the file is
    removed and every dataset appended.

    Parameters
    ----------
    path : Path
        The file.
    datasets : list of dict
        pyuff dataset dictionaries.
    """
    path = Path(path)
    path.unlink(missing_ok=True)
    # pyuff's writer catches everything with a bare ``except:``, so a Ctrl-C that lands inside it
    # would come out as "Error writing data-set #58": SIGINT is held while pyuff writes and
    # delivered (as KeyboardInterrupt) once it has finished
    hold = hasattr(signal, "pthread_sigmask") and threading.current_thread() is threading.main_thread()
    if hold:
        signal.pthread_sigmask(signal.SIG_BLOCK, {signal.SIGINT})
    try:
        pyuff.UFF(str(path)).write_sets(datasets, mode="add")
    finally:
        if hold:
            signal.pthread_sigmask(signal.SIG_UNBLOCK, {signal.SIGINT})
