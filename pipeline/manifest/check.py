"""The manifest's checks: every key, type, band, file and name of a parsed manifest, each
problem with the line of its header, raised together (see :mod:`pipeline.manifest`)."""

from __future__ import annotations

import os
import re
import stat
import sys
from array import array
from dataclasses import replace
from difflib import get_close_matches
from hashlib import blake2b
from pathlib import Path

import numpy as np

from pipeline.errors import InputError
from pipeline.manifest.model import (FRF_KEYS, MEASURED, METHODS, MODAL_KINDS, Experiment,
                                     Manifest, Recording, frf_settings)
from pipeline.manifest.store import Builder


#: The keys each table of a manifest may hold (any other is refused, with the nearest of these).
CAMPAIGN_KEYS = ("title",)
EXPERIMENT_KEYS = ("id", "section", "title", "mode", "tables", "parameters", "recording")
RECORDING_KEYS = ("condition", "kind", "method", "role", "file", "band_hz", "dataset", "modes",
                  "form", "input", "output", "frf", "amplitude", "keep_hz", "drop_hz",
                  "pick_tolerance", "covariates", "geometry", "trace_lines")


def _known_keys(d: dict, allowed: tuple[str, ...], where: str, path: Path) -> None:
    """Refuse a key of `d` not in `allowed`, naming the nearest allowed one (a misspelt key was
    ignored: ``mode = 2`` for ``modes`` fitted one mode without a word)."""
    for key in d:
        if key not in allowed:
            near = get_close_matches(str(key), allowed, n=1, cutoff=0.6)
            hint = f"did you mean {near[0]!r}?" if near else f"keys: {', '.join(allowed)}"
            raise InputError(f"{where}: unknown key {key!r} ({hint})", path)


def _need(d: dict, key: str, kind: type | tuple[type, ...], where: str, path: Path):
    if key not in d:
        raise InputError(f"{where}: missing key {key!r}", path)
    value = d[key]
    if not isinstance(value, kind) or isinstance(value, bool) and kind is not bool:
        names = kind.__name__ if isinstance(kind, type) else " or ".join(k.__name__ for k in kind)
        raise InputError(f"{where}: {key} = {value!r} is not a {names}", path)
    return value


class _Inside:
    """Resolves a manifest's file names inside its campaign folder `root` (resolved once): it
    refuses absolute paths, ``..``, links leading out and files that do not exist. Folders are
    resolved once each (a campaign's 10^5 files lie in a few): a file costs one ``lstat``, and a
    full resolution only where it is itself a link.

    Paths are strings joined as :mod:`pathlib` joins them (``a//b/./c`` is ``a/b/c``; a root of
    ``.`` is left out), without a ``Path`` per file: CPython 3.11's pathlib interns every part of
    every path it parses, and the file names of 10^5 recordings would churn the interpreter's
    table of interned strings, whose reallocations leave the engine's memory growing with the
    campaign."""

    #: Resolved folders remembered at most (then forgotten together).
    FOLDERS = 4096

    def __init__(self, root: Path, manifest: Path):
        self.root, self.manifest = root, manifest
        self.resolved = os.path.realpath(root)
        self._inside = self.resolved.rstrip("/") + "/"  # what a path inside begins with
        top = str(root)
        self._prefix = "" if top == "." else top if top.endswith("/") else top + "/"
        self._folders: dict[str, str] = {}

    def _folder(self, folder: str) -> str:
        found = self._folders.get(folder)
        if found is None:
            if len(self._folders) >= self.FOLDERS:
                self._folders.clear()
            found = self._folders[folder] = os.path.realpath(folder or ".")
        return found

    def __call__(self, relative: str) -> str:
        if "\0" in relative:  # no file system takes it (os.lstat would raise ValueError)
            raise InputError(f"file {relative!r} is not a file name (it holds a NUL character)",
                             self.manifest)
        parts = [p for p in relative.split("/") if p and p != "."]
        if relative.startswith("/") or ".." in parts:
            raise InputError(f"file {relative!r} must be a path inside the campaign folder",
                             self.manifest)
        path = self._prefix + "/".join(parts) if parts else str(self.root)
        try:
            st = os.lstat(path)
        except OSError:
            st = None
        link = st is not None and stat.S_ISLNK(st.st_mode)
        folder, name = os.path.split(path)
        full = os.path.realpath(path) if link else os.path.join(self._folder(folder), name)
        if not (full == self.resolved or full.startswith(self._inside)):
            raise InputError(f"file {relative!r} leads outside the campaign folder",
                             self.manifest)
        if link:
            try:
                st = os.stat(full)
            except OSError:
                st = None
        if st is None:
            raise InputError(f"file {relative!r} named by the manifest does not exist",
                             self.manifest)
        if not stat.S_ISREG(st.st_mode):
            kind = ("a folder" if stat.S_ISDIR(st.st_mode) else "a FIFO (named pipe)"
                    if stat.S_ISFIFO(st.st_mode) else "a socket" if stat.S_ISSOCK(st.st_mode)
                    else "a device" if stat.S_ISCHR(st.st_mode) or stat.S_ISBLK(st.st_mode)
                    else "not a regular file")
            raise InputError(f"file {relative!r} named by the manifest is {kind}, not a file "
                             "of data", self.manifest)
        return path


def _band(value, where: str, path: Path) -> tuple[float, float]:
    if (not isinstance(value, list) or len(value) != 2 or
            not all(isinstance(v, (int, float)) and not isinstance(v, bool) for v in value)):
        raise InputError(f"{where}: band_hz = {value!r} is not a pair of numbers", path)
    lo, hi = float(value[0]), float(value[1])
    if not (0 <= lo < hi):
        raise InputError(f"{where}: band_hz = {value!r} is not an increasing pair of frequencies "
                         ">= 0", path)
    return lo, hi


_EXPERIMENT = re.compile(r"^[ \t]*\[\[[ \t]*experiment[ \t]*\]\][ \t]*(?:#.*)?$", re.M)
#: A condition's name: free (``open-loop``, ``gain_2``...), "model" being the reference kinds'.
_CONDITION = re.compile(r"[A-Za-z][A-Za-z0-9_-]*")
#: An experiment's id: it names the experiment's folder in the build and its make targets, so a
#: simple name (a ``/``, ``..``, a space or a NUL would lead out of the build folder, break make
#: or the file system).
_ID = re.compile(r"\w[\w.+-]*")
#: Experiment ids the build folder reserves: the engine's summary and the default reports folder
#: (an experiment's folder of that name would collide with them; compared case-blind).
RESERVED_IDS = ("campaign.json", "reports")
_RECORDING = re.compile(
    r"^[ \t]*\[\[[ \t]*experiment[ \t]*\.[ \t]*recording[ \t]*\]\][ \t]*(?:#.*)?$", re.M)


def _header_lines(text: str | None) -> list[tuple[int, list[int]]]:
    """Per ``[[experiment]]`` header, in order: its line and those of its
    ``[[experiment.recording]]`` headers (one pass over the text)."""
    if not text:
        return []
    events = sorted([(m.start(), True) for m in _EXPERIMENT.finditer(text)] +
                    [(m.start(), False) for m in _RECORDING.finditer(text)])
    out, line, last = [], 1, 0
    for pos, is_experiment in events:
        line += text.count("\n", last, pos)
        last = pos
        if is_experiment:
            out.append((line, []))
        elif out:
            out[-1][1].append(line)
    return out


#: Problems an error lists at most (a mistake repeated over 10^4 recordings would otherwise
#: fill the terminal with one line).
MAX_LISTED = 20


class _Problems:
    """Every problem of a manifest, each with where it is; raised together at the end."""

    def __init__(self, path: Path):
        self.path, self.found = path, []

    def add(self, err: InputError, exp: int | None = None, rec: int | None = None) -> None:
        self.found.append((exp, rec, err.message))

    def raise_all(self) -> None:
        if not self.found:
            return
        if len(self.found) == 1:
            exp, rec, msg = self.found[0]
            raise InputError(msg, self.path)
        try:
            text = self.path.read_text(encoding="utf-8")
        except (OSError, UnicodeDecodeError):
            text = None
        lines = _header_lines(text)

        def line(exp, rec):
            if exp is None or exp > len(lines):
                return ""
            at, recs = lines[exp - 1]
            return f"line {recs[rec - 1] if rec is not None and rec <= len(recs) else at}: "

        shown = self.found[:MAX_LISTED]
        more = len(self.found) - len(shown)
        raise InputError(f"{len(self.found)} problems: " + "; ".join(
            f"{line(exp, rec)}{msg}" for exp, rec, msg in shown) +
            (f"; and {more} more (fix these, then run again to see the rest)" if more else ""),
            self.path)


def _frf_options(rec: dict, where: str, path: Path) -> tuple[tuple[str, object], ...]:
    """A ``time-frf`` recording's channels (``input``, ``output``: a column name, a dataset
    number or node:direction, as ``pipeline frf`` reads them) and its optional ``frf`` table of
    settings, checked as :class:`pipeline.spectral.FRFSettings` checks them."""
    from pipeline.spectral import FRFSettings

    found = {}
    for key in ("input", "output"):
        value = _need(rec, key, (str, int), where, path)
        found[key] = str(value)
    table = rec.get("frf", {})
    if not isinstance(table, dict):
        raise InputError(f"{where}: frf = {table!r} is not a table", path)
    for key, value in table.items():
        if key not in FRF_KEYS:
            raise InputError(f"{where}: frf.{key} is not one of {', '.join(FRF_KEYS)}", path)
        want = FRF_KEYS[key]
        # a number is an int or a float, never a bool (TOML's true is no overlap)
        ok = (isinstance(value, (int, float)) and not isinstance(value, bool) if want is float
              else isinstance(value, want))
        if not ok:
            raise InputError(f"{where}: frf.{key} = {value!r} is not a "
                             f"{'number' if want is float else want.__name__}", path)
        found[key] = float(value) if want is float else value
    if "df_hz" in found and "segment_s" in found:
        raise InputError(f"{where}: give frf.df_hz or frf.segment_s, not both", path)
    try:
        FRFSettings(**frf_settings(found))
    except InputError as err:
        raise InputError(f"{where}: frf: {err.message.replace('--', '')}", path) from None
    return tuple(sorted(found.items()))


class _Several(InputError):
    """Several independent problems of one recording (:func:`_recording`), each listed."""

    def __init__(self, errors: list[InputError]):
        super().__init__("; ".join(e.message for e in errors), errors[0].file)
        self.errors = errors


def _recording(rec, j: int, where: str, exp_id: str, inside, path: Path) -> list[Recording]:
    """One recording table, checked: every problem found that does not follow from another
    (an unknown key, a bad condition, kind, role, dataset, modes, form, file or band) is raised
    together (:class:`_Several`), not only the first."""
    intern = sys.intern  # the names every recording repeats are kept once
    rwhere = f"{where}, recording {j}"
    if not isinstance(rec, dict):
        raise InputError(f"{rwhere} is not a table", path)
    errors: list[InputError] = []

    def attempt(check, default=None):
        try:
            return check()
        except InputError as err:
            errors.append(err)
            return default

    attempt(lambda: _known_keys(rec, RECORDING_KEYS, rwhere, path))
    condition = attempt(lambda: _condition(rec, rwhere, path))
    kind = attempt(lambda: _kind(rec, rwhere, path))
    method = attempt(lambda: _method(rec, kind, condition, rwhere, path)) if kind else None
    role = attempt(lambda: _role(rec, kind, rwhere, path)) if kind else None
    dataset = attempt(lambda: _dataset(rec, rwhere, path))
    n_modes = attempt(lambda: _modes(rec, kind, rwhere, path))
    form = attempt(lambda: _form(rec, rwhere, path))
    file = attempt(lambda: _need(rec, "file", str, rwhere, path))
    full = attempt(lambda: inside(file)) if file is not None else None
    frf = attempt(lambda: _frf_options(rec, rwhere, path)) if kind == "time-frf" else None
    amplitude = attempt(lambda: _amplitude(rec, method, rwhere, path), False)
    picks = attempt(lambda: _picks(rec, kind, rwhere, path), ((), ()))
    tolerance = attempt(lambda: _pick_tolerance(rec, rwhere, path))
    covariates = attempt(lambda: _covariates(rec, kind, rwhere, path), ())
    geometry = attempt(lambda: _geometry_file(rec, kind, inside, rwhere, path))
    trace_lines = attempt(lambda: _trace_lines(rec, kind, rwhere, path), ())
    band = (attempt(lambda: _band(_need(rec, "band_hz", list, rwhere, path), rwhere, path))
            if kind in MEASURED else None)
    if errors:
        raise errors[0] if len(errors) == 1 else _Several(errors)
    one = Recording(
        experiment=exp_id, condition=intern(condition), kind=intern(kind),
        role=intern(role), file=file, path=full, method=intern(method), band_hz=band,
        dataset=dataset, modes=n_modes, form=form, frf=frf, amplitude=amplitude,
        keep_hz=picks[0], drop_hz=picks[1], pick_tolerance=tolerance, covariates=covariates,
        geometry_path=geometry, trace_lines=trace_lines)
    if not isinstance(dataset, tuple):
        return [one]
    # a multi-channel file: one recording per dataset, its role numbered (<role>-<dataset>)
    return [replace(one, dataset=k, role=intern(f"{role}-{k}")) for k in dataset]


def _modal_only(rec: dict, keys: tuple[str, ...], kind: str | None, where: str,
                path: Path) -> None:
    """Refuse `keys` given on a recording that is no frf-set or ambient one."""
    given = [k for k in keys if k in rec]
    if given and kind not in MODAL_KINDS:
        raise InputError(f"{where}: {given[0]} is for an frf-set (modal) or ambient (oma) "
                         f"recording, not {kind}", path)


def _geometry_file(rec: dict, kind: str | None, inside, where: str, path: Path) -> str | None:
    """``geometry = "nodes.csv"``: a UFF file or node table inside the campaign folder giving
    an FRF set's or ambient recording's nodes, as ``modal --geometry``."""
    _modal_only(rec, ("geometry",), kind, where, path)
    geometry = rec.get("geometry")
    if geometry is not None and not isinstance(geometry, str):
        raise InputError(f"{where}: geometry = {geometry!r} must be a file name", path)
    return inside(geometry) if geometry is not None else None


def _trace_lines(rec: dict, kind: str | None, where: str, path: Path) -> tuple:
    """``trace_lines = [[1, 2, 3], [3, 4]]``: lines along chains of node numbers (0 lifting
    the pen), as ``modal --trace-lines 1-2-3 3-4``."""
    _modal_only(rec, ("trace_lines",), kind, where, path)
    lines = rec.get("trace_lines", [])
    if not isinstance(lines, list) or not all(
            isinstance(chain, list) and len(chain) >= 2 and all(
                isinstance(n, int) and not isinstance(n, bool) and n >= 0 for n in chain)
            for chain in lines):
        raise InputError(f"{where}: trace_lines = {lines!r} must be a list of chains of node "
                         "numbers (trace_lines = [[1, 2, 3], [3, 4]])", path)
    return tuple(tuple(chain) for chain in lines)


def _covariates(rec: dict, kind: str | None, where: str, path: Path) -> tuple:
    """``covariates = {temperature_c = 12.5}``: what was measured beside an ambient recording,
    which a monitoring campaign regresses out of its bands (name, finite number pairs)."""
    value = rec.get("covariates")
    if value is None:
        return ()
    if kind != "ambient":
        raise InputError(f"{where}: covariates are for an ambient recording (monitoring), not "
                         f"{kind}", path)
    if not isinstance(value, dict) or not value or not all(
            isinstance(k, str) and k.isidentifier() and isinstance(v, (int, float)) and
            not isinstance(v, bool) and np.isfinite(v) for k, v in value.items()):
        raise InputError(f"{where}: covariates = {value!r} must be a table of names and finite "
                         "numbers (covariates = {temperature_c = 12.5})", path)
    return tuple(sorted((k, float(v)) for k, v in value.items()))


def _amplitude(rec: dict, method: str | None, where: str, path: Path) -> bool:
    """``amplitude = true``: a log decrement also gives zeta over the decay's amplitude."""
    value = rec.get("amplitude", False)
    if not isinstance(value, bool):
        raise InputError(f"{where}: amplitude = {value!r} must be true or false", path)
    if value and method != "log-decrement":
        raise InputError(f"{where}: amplitude = true is for method log-decrement, not "
                         f"{method}", path)
    return value


def _picks(rec: dict, kind: str | None, where: str, path: Path) -> tuple:
    """``keep_hz`` and ``drop_hz`` (lists of positive frequencies): an FRF set's columns
    chosen by hand, as ``modal --keep`` and ``--drop``."""
    _modal_only(rec, ("keep_hz", "drop_hz", "pick_tolerance"), kind, where, path)
    lists = []
    for key in ("keep_hz", "drop_hz"):
        value = rec.get(key, [])
        if not isinstance(value, list) or not all(
                isinstance(v, (int, float)) and not isinstance(v, bool) and v > 0
                for v in value):
            raise InputError(f"{where}: {key} = {value!r} must be a list of positive "
                             "frequencies, Hz", path)
        lists.append(tuple(float(v) for v in value))
    return tuple(lists)


def _pick_tolerance(rec: dict, where: str, path: Path) -> float | None:
    """``pick_tolerance``: how near a kept or dropped frequency a column lies (a share of the
    frequency), as ``modal --pick-tolerance``."""
    tol = rec.get("pick_tolerance")
    if tol is not None and (isinstance(tol, bool) or not isinstance(tol, (int, float)) or
                            not 0 < tol < 0.5):
        raise InputError(f"{where}: pick_tolerance = {tol!r} must be a share of the frequency "
                         "between 0 and 0.5", path)
    return None if tol is None else float(tol)


def _condition(rec: dict, where: str, path: Path) -> str:
    condition = _need(rec, "condition", str, where, path)
    if not _CONDITION.fullmatch(condition):
        raise InputError(f"{where}: condition {condition!r} must be a simple name (letters, "
                         "digits, '-' and '_'; e.g. uncontrolled, controlled, open-loop)", path)
    return condition


def _kind(rec: dict, where: str, path: Path) -> str:
    kind = _need(rec, "kind", str, where, path)
    if kind not in METHODS:
        raise InputError(f"{where}: kind {kind!r} is not one of {', '.join(METHODS)}", path)
    return kind


def _method(rec: dict, kind: str, condition: str | None, where: str, path: Path) -> str:
    method = _need(rec, "method", str, where, path)
    if method not in METHODS[kind]:
        raise InputError(f"{where}: method {method!r} does not reduce a {kind} record "
                         f"(use {', '.join(METHODS[kind])})", path)
    if condition is not None and (condition == "model") == (kind in MEASURED):
        raise InputError(f"{where}: a {kind} is {'not ' if kind in MEASURED else ''}"
                         "recorded under the condition 'model'", path)
    return method


def _role(rec: dict, kind: str, where: str, path: Path) -> str:
    # the role defaults to the kind, as a simple name (frf-set -> frf_set)
    role = rec.get("role", None if kind == "time" else kind.replace("-", "_"))
    if role is None:
        raise InputError(f"{where}: a time record needs a role (what it records, e.g. "
                         "role = \"decay\")", path)
    if not isinstance(role, str) or not role.isidentifier():
        raise InputError(f"{where}: role {role!r} must be a simple name", path)
    return role


def _dataset(rec: dict, where: str, path: Path) -> int | tuple[int, ...] | None:
    """``dataset = 3``, or a list of a multi-channel file's datasets (``dataset = [1, 2, 3]``:
    one recording each)."""
    dataset = rec.get("dataset")
    many = isinstance(dataset, list)
    values = dataset if many else [dataset]
    if dataset is not None and (not values or len(set(map(str, values))) != len(values) or any(
            not isinstance(d, int) or isinstance(d, bool) or d < 1 for d in values)):
        raise InputError(f"{where}: dataset = {dataset!r} is not a positive integer or a list "
                         "of distinct ones", path)
    return tuple(values) if many else dataset


def _modes(rec: dict, kind: str | None, where: str, path: Path) -> int | None:
    # a set's modes are chosen from its stabilization diagram unless the manifest says how many
    n_modes = rec.get("modes", None if kind in MODAL_KINDS else 1)
    if n_modes is not None and (not isinstance(n_modes, int) or isinstance(n_modes, bool) or
                                n_modes < 1):
        raise InputError(f"{where}: modes = {n_modes!r} is not a positive integer", path)
    return n_modes


def _form(rec: dict, where: str, path: Path) -> str | None:
    form = rec.get("form")
    if form is not None and form not in ("receptance", "mobility", "accelerance", "ratio"):
        raise InputError(f"{where}: form = {form!r} is not one of receptance, mobility, "
                         "accelerance, ratio", path)
    return form


def _check_id(exp_id: str, where: str, path: Path) -> None:
    """Refuse an experiment id that is not a simple name, or is reserved by the build folder."""
    if not _ID.fullmatch(exp_id):
        raise InputError(f"{where}: the id must be a simple name (letters, digits and "
                         "'_', '.', '+', '-' after the first; it names the experiment's "
                         "folder in the build)", path)
    if exp_id.casefold() in RESERVED_IDS:
        raise InputError(f"{where}: the id is reserved (the build folder's "
                         f"{exp_id.casefold()!r}); choose another", path)


def _parameters(exp: dict, where: str, path: Path) -> dict:
    """The experiment's parameters, each a table with a value and a source."""
    params = exp.get("parameters", {})
    if not isinstance(params, dict):
        raise InputError(f"{where}: parameters is not a table", path)
    for name, p in params.items():
        if not isinstance(p, dict) or "value" not in p or not isinstance(p.get("source"), str):
            raise InputError(f"{where}: parameter {name!r} needs a value and a source", path)
    return params


def _recordings(exp: dict, where: str, exp_id: str, inside, path: Path, problems,
                i: int) -> list:
    """The experiment's recordings, checked; each one's problems added to `problems` (its
    experiment `i` and recording number), a twice-named condition and role refused."""
    recordings = []
    for j, rec in enumerate(_need(exp, "recording", list, where, path), start=1):
        try:
            recordings += _recording(rec, j, where, exp_id, inside, path)
        except _Several as several:
            for err in several.errors:
                problems.add(err, i, j)
        except InputError as err:
            problems.add(err, i, j)
    keys = [r.key for r in recordings]
    if len(set(keys)) != len(keys):
        raise InputError(f"{where}: two recordings share condition and role", path)
    return recordings


def _fields(exp: dict, where: str, path: Path) -> tuple[int, str, list]:
    """The experiment's first mode number, section and tables, typed."""
    mode = exp.get("mode", 1)
    if not isinstance(mode, int) or isinstance(mode, bool):
        raise InputError(f"{where}: mode = {mode!r} is not a int", path)
    section = exp.get("section", "")
    if not isinstance(section, str):
        raise InputError(f"{where}: section = {section!r} is not a str", path)
    tables = exp.get("tables", [])
    if not isinstance(tables, list) or not all(isinstance(t, str) for t in tables):
        raise InputError(f"{where}: tables must be a list of table names", path)
    return mode, section, tables


def checked(data: dict, path: Path, blocks=None) -> Manifest:
    """The manifest of the parsed TOML `data` read from `path`, checked; its experiments' tables
    from `blocks` (an iterator, one at a time) where given, else from ``data["experiment"]``.

    Every problem is collected and raised at once, each with the line of its experiment or
    recording header, so that a new manifest is corrected in one round. ``section`` and
    ``mode`` (the experiment's first mode number) are optional; condition names are free.

    Parameters
    ----------
    data : dict
        The parsed TOML (its campaign header, and its experiments where `blocks` is None).
    path : Path
        The manifest file (its folder is the campaign's).
    blocks : iterator of dict, optional
        The experiments' parsed tables, one at a time.

    Returns
    -------
    Manifest
        The checked campaign.

    Raises
    ------
    InputError
        Every problem found, one per line, each with the line of its header.
    """
    root = path.parent
    inside = _Inside(root, path)
    campaign = _need(data, "campaign", dict, "manifest", path)
    title = _need(campaign, "title", str, "[campaign]", path)
    _known_keys(campaign, CAMPAIGN_KEYS, "[campaign]", path)
    experiments = Builder()
    # the ids' 64-bit hashes, in order (8 bytes each, no object per experiment: a campaign of
    # 10^5 experiments would hold its ids for the whole check); twice-named ids are found at
    # the end. The experiments not checked whole are few: number -> id (None where unread)
    seen = array("Q")
    failed: dict[int, str | None] = {}
    problems = _Problems(path)
    intern = sys.intern
    for i, exp in enumerate(blocks if blocks is not None else
                            _need(data, "experiment", list, "manifest", path), start=1):
        where, exp_id = f"experiment {i}", None
        try:
            if not isinstance(exp, dict):
                raise InputError(f"{where} is not a table", path)
            exp_id = _need(exp, "id", str, where, path)
            where = f"experiment {exp_id!r}"
            _known_keys(exp, EXPERIMENT_KEYS, where, path)
            seen.append(_id_hash(exp_id))
            _check_id(exp_id, where, path)
            params = _parameters(exp, where, path)
            recordings = _recordings(exp, where, exp_id, inside, path, problems, i)
            mode, section, tables = _fields(exp, where, path)
            experiments.add(Experiment(
                id=exp_id, section=intern(section), title=_need(exp, "title", str, where, path),
                mode=mode, tables=tuple(tables), parameters=params, recordings=tuple(recordings)))
        except InputError as err:
            problems.add(err, i)
            failed[i] = exp_id  # where its id was read, it may be another's twin
    done = experiments.done()
    _twice(seen, done, failed, problems, path)
    problems.raise_all()
    return Manifest(path=path, root=root, title=title, experiments=done)


def _id_hash(exp_id: str) -> int:
    """An experiment id's 64-bit hash (BLAKE2b)."""
    return int.from_bytes(blake2b(exp_id.encode(), digest_size=8).digest(), "little")


def _twice(hashes: array, done, failed: dict, problems: "_Problems", path: Path) -> None:
    """Add a problem for every experiment whose id an earlier one has: `hashes` are the
    :func:`_id_hash` of every id read, in order (sorted here, in place: no copy of them), `done`
    the experiments checked whole and `failed` the ids of the others by number (1-based). Only
    where two hashes are equal are the experiments read again, to name the twins."""
    if len(hashes) < 2:
        return

    h = np.frombuffer(hashes, dtype=np.uint64)
    h.sort()
    twins = {int(x) for x in h[1:][h[1:] == h[:-1]]}
    del h
    if not twins:
        return
    first: dict[str, int] = {}
    checked_whole = iter(done)
    for number in range(1, len(done) + len(failed) + 1):
        exp_id = failed[number] if number in failed else next(checked_whole).id
        if exp_id is None or _id_hash(exp_id) not in twins:
            continue
        if exp_id in first:  # not merely a collision of the hashes
            problems.add(InputError(f"experiment {exp_id!r} appears twice", path), number)
        else:
            first[exp_id] = number
    problems.found.sort(key=lambda found: found[0] or 0)
