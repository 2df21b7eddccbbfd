"""Shared fixtures: analytic FRFs and files written by pyuff itself (another tool than ours)."""

from __future__ import annotations

import hashlib
import os
import subprocess
import sys
from pathlib import Path


def _same_kernels_as_make() -> None:
    """The CPU settings the Makefile exports (see its comment), for a bare ``pytest``: an
    AVX-512 machine otherwise rounds OpenBLAS's and NumPy's kernels differently in the last bit,
    and the byte-identity tests fail. Set before NumPy is imported; the environment overrides."""
    try:
        with open("/proc/cpuinfo", encoding="ascii", errors="replace") as f:
            avx2 = " avx2" in f.read()
    except OSError:
        avx2 = False
    if avx2 and "numpy" not in sys.modules:
        os.environ.setdefault("OPENBLAS_CORETYPE", "Haswell")
        os.environ.setdefault("NPY_DISABLE_CPU_FEATURES", "X86_V4 AVX512_ICL AVX512_SPR")


_same_kernels_as_make()

import numpy as np  # noqa: E402  (after the CPU settings)
import pytest  # noqa: E402
import pyuff  # noqa: E402

from pipeline.records import Channel, FRFRecord  # noqa: E402

ROOT = Path(__file__).resolve().parents[1]


def sdof_receptance(freq_hz, fn_hz, zeta, k_n_m=1.0):
    """Receptance, m/N, of a viscous SDOF with stiffness `k_n_m`."""
    w = 2 * np.pi * np.asarray(freq_hz, dtype=float)
    wn = 2 * np.pi * fn_hz
    return (wn ** 2 / k_n_m) / (wn ** 2 - w ** 2 + 2j * zeta * wn * w)


def make_frf(freq_hz, h, response="displacement", reference="force", coherence=None,
             n_averages=None):
    return FRFRecord(freq_hz=freq_hz, h=h, response=Channel("resp", response),
                     reference=Channel("ref", reference), coherence=coherence,
                     n_averages=n_averages, source="test")


def pyuff_frf_file(path: Path, freq_hz, h, *, coherence=None, binary=False, num_type=12,
                   num_label="m/s^2", den_type=13, den_label="N", id2="NONE", extra=()):
    """An FRF file written directly with pyuff (not through pipeline.io)."""
    common = dict(binary=int(binary), rsp_node=7, rsp_dir=3, ref_node=1, ref_dir=3,
                  abscissa_spacing=1, abscissa_spec_data_type=18, abscissa_axis_units_lab="Hz",
                  id1="written by pyuff in a test", id2=id2, id3="01-JAN-88 00:00:00",
                  x=np.asarray(freq_hz, dtype=float))
    sets = [pyuff.prepare_58(func_type=4, data=np.asarray(h, dtype=complex),
                             ordinate_spec_data_type=num_type, ordinate_axis_units_lab=num_label,
                             orddenom_spec_data_type=den_type, orddenom_axis_units_lab=den_label,
                             **common)]
    if coherence is not None:
        sets.append(pyuff.prepare_58(func_type=6, data=np.asarray(coherence, dtype=float),
                                     ordinate_spec_data_type=1, ordinate_axis_units_lab="NONE",
                                     orddenom_spec_data_type=0, **common))
    sets.extend(extra)
    path.unlink(missing_ok=True)
    pyuff.UFF(str(path)).write_sets(sets, mode="add")
    return path


@pytest.fixture
def rng():
    return np.random.default_rng(20261213)


def tree_hashes(folder: Path) -> dict[str, str]:
    return {str(p.relative_to(folder)): hashlib.sha256(p.read_bytes()).hexdigest()
            for p in sorted(folder.rglob("*")) if p.is_file()}


def make_campaign(out: Path, *goals: str, raw: Path | None = None, check: bool = True):
    args = ["make", "-j2", "--no-print-directory", "-C", str(ROOT), f"BUILD={out}/build",
            "BOOTSTRAP=", f"PIPELINE={sys.executable} -m pipeline"]
    if raw is None:
        args.append(f"REPORTS={out}/reports")
    else:  # another campaign: its tables go below its build folder by default
        args.append(f"RAW={raw}")
    return subprocess.run(args + list(goals), capture_output=True, text=True, check=check)


@pytest.fixture(scope="session")
def built(tmp_path_factory):
    """One make run on the shipped raw/ into a temporary build and reports folder."""
    out = tmp_path_factory.mktemp("make")
    before = tree_hashes(ROOT / "raw")
    make_campaign(out, "all")
    return out, before
