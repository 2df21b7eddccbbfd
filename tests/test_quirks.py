"""Files as other tools write them (built by hand from the UFF 58 layout, not with pyuff).

Covered: CRLF and LF line ends; non-ASCII characters in the ID lines (UTF-8 and Latin-1); a
58b file whose ASCII header uses CRLF and whose binary block is written by hand, with its byte
count as the specification defines it; uneven abscissae and several datasets per file (in
test_io.py); function types the pipeline does not reduce (PSD, in test_io.py and the corpus).
"""

from __future__ import annotations

import struct

import numpy as np

from pipeline.io import read_frf

from conftest import sdof_receptance

F = 4.0 + 0.01 * np.arange(64)
H = sdof_receptance(F, 4.3, 0.02)


def _records(binary: bool, n_bytes: int, eol: str, id1: str) -> str:
    head = "    -1" + eol
    head += (f"    58b{1:6d}{2:6d}{11:12d}{n_bytes:12d}{0:6d}{0:6d}{0:12d}{0:12d}" if binary
             else "    58") + eol
    for text in (id1, "run=quirk averages=4", "05-APR-88 09:00:00", "NONE", "NONE"):
        head += f"{text:<80}" + eol
    head += f"{4:5d}{0:10d}{0:5d}{0:10d} {'ACCEL':>10}{2:10d}{3:4d} {'FORCE':>10}{1:10d}{3:4d}" + eol
    head += f"{6:10d}{F.size:10d}{1:10d}{F[0]:13.5e}{0.01:13.5e}{0.0:13.5e}" + eol
    for typ, lab in ((18, "Hz"), (12, "m/s^2"), (13, "N"), (0, "NONE")):
        head += f"{typ:10d}{0:5d}{0:5d}{0:5d} {'NONE':<20} {lab:<20}" + eol
    return head


def test_crlf_and_non_ascii_ascii_uff(tmp_path):
    for eol, encoding in (("\r\n", "utf-8"), ("\n", "latin-1")):
        text = _records(False, 0, eol, "Prüfstand µ-Beschleunigung / Kraft")
        values = np.column_stack([H.real, H.imag]).ravel()
        for k in range(0, values.size, 4):
            text += "".join(f"{v:20.11e}" for v in values[k:k + 4]) + eol
        text += "    -1" + eol
        path = tmp_path / f"quirk_{encoding}.uff"
        path.write_bytes(text.encode(encoding))
        rec = read_frf(path)
        assert rec.form == "accelerance" and rec.n_averages == 4
        np.testing.assert_allclose(rec.h, H, rtol=1e-10)
        assert "Pr" in rec.settings["id1"]


def test_hand_written_58b_with_crlf_header(tmp_path):
    payload = b"".join(struct.pack("<dd", h.real, h.imag) for h in H)
    text = _records(True, len(payload), "\r\n", "written by another tool")
    path = tmp_path / "other_writer.uff"
    path.write_bytes(text.encode("ascii") + payload + b"    -1\r\n")
    rec = read_frf(path)
    np.testing.assert_array_equal(rec.h, H)
    np.testing.assert_allclose(rec.freq_hz, F, rtol=1e-12)
