"""Readers: round trips against files written by pyuff itself, units, forms, and every refusal."""

from __future__ import annotations

import numpy as np
import pytest
import pyuff

from pipeline.errors import InputError
from pipeline.io import read_entries, read_frf, read_time
from pipeline.io import csv as csv_format, delimited
from pipeline.records import Channel, FRFRecord, TimeRecord

from conftest import pyuff_frf_file, sdof_receptance

F = 4.0 + 0.01 * np.arange(200)
H = sdof_receptance(F, 5.0, 0.01)


@pytest.mark.parametrize("binary", [False, True])
def test_uff_frf_round_trip_with_coherence(tmp_path, binary):
    coh = np.linspace(0.9, 1.0, F.size)
    path = pyuff_frf_file(tmp_path / "a.uff", F, H, coherence=coh, binary=binary,
                          num_type=8, num_label="m", id2="run=x averages=25")
    rec = read_frf(path)
    assert rec.form == "receptance"
    assert rec.unit == "m/N"
    assert rec.n_averages == 25
    assert rec.settings["date"] == "01-JAN-88 00:00:00"
    np.testing.assert_allclose(rec.freq_hz, F, rtol=1e-12)
    # ASCII holds 12 significant digits (E20.12), binary is exact
    np.testing.assert_allclose(rec.h, H, rtol=1e-15 if binary else 1e-10)
    np.testing.assert_allclose(rec.coherence, coh, rtol=1e-10)
    assert rec.response.node == 7 and rec.reference.node == 1


@pytest.mark.parametrize("num_type,num_label,den_label,form,scale", [
    (12, "g", "N", "accelerance", 9.80665),
    (11, "mm/s", "N", "mobility", 1e-3),
    (8, "NONE", "lbf", "receptance", 1 / 4.4482216152605),
    (1, "V", "V", "V/V", 1.0),
])
def test_uff_form_and_calibration_to_si(tmp_path, num_type, num_label, den_label, form, scale):
    den_type = 1 if den_label == "V" else 13
    path = pyuff_frf_file(tmp_path / "a.uff", F, H, num_type=num_type, num_label=num_label,
                          den_type=den_type, den_label=den_label)
    rec = read_frf(path)
    assert rec.form == form
    np.testing.assert_allclose(rec.h, H * scale, rtol=1e-10)


def test_uff_time_record_and_dataset_choice(tmp_path):
    t_set = pyuff.prepare_58(binary=1, func_type=1, rsp_node=3, rsp_dir=0, ref_node=0, ref_dir=0,
                             abscissa_spacing=1, abscissa_spec_data_type=17,
                             abscissa_axis_units_lab="s", ordinate_spec_data_type=1,
                             ordinate_axis_units_lab="mV", orddenom_spec_data_type=0,
                             data=np.arange(64.0), x=np.arange(64) / 256)
    path = pyuff_frf_file(tmp_path / "a.uff", F, H, extra=[t_set, t_set])
    entries = read_entries(path)
    assert [e.kind for e in entries] == ["frf", "time", "time"]
    with pytest.raises(InputError, match="holds 2 time records; choose one with --dataset K"):
        read_time(path)
    rec = read_time(path, dataset=3)
    assert isinstance(rec, TimeRecord)
    assert rec.dt_s == 1 / 256
    np.testing.assert_allclose(rec.values, np.arange(64.0) * 1e-3)
    assert read_frf(path).form == "accelerance"
    with pytest.raises(InputError, match="dataset 2 is UFF 58b function type 1"):
        read_frf(path, dataset=2)
    with pytest.raises(InputError, match="--dataset 9 does not exist"):
        read_frf(path, dataset=9)


def test_unsupported_function_type_is_listed_not_reduced(tmp_path):
    psd = pyuff.prepare_58(func_type=9, rsp_node=3, rsp_dir=3, ref_node=3, ref_dir=3,
                           abscissa_spacing=1, abscissa_spec_data_type=18,
                           ordinate_spec_data_type=12, orddenom_spec_data_type=0,
                           data=np.ones(F.size), x=F)
    path = tmp_path / "psd.uff"
    pyuff.UFF(str(path)).write_sets([psd], mode="add")
    with pytest.raises(InputError, match=r"holds no FRF; it holds: 1: .*power spectral density"):
        read_frf(path)


def _good(tmp_path):
    return pyuff_frf_file(tmp_path / "good.uff", F, H, coherence=np.full(F.size, 0.99))


def test_truncated_uff_is_refused(tmp_path):
    data = _good(tmp_path).read_bytes()
    for cut, message in ((len(data) // 3, "truncated"), (len(data) - 10, "truncated"),
                         (200, "truncated")):
        bad = tmp_path / f"cut{cut}.uff"
        bad.write_bytes(data[:cut])
        with pytest.raises(InputError, match=message) as err:
            read_frf(bad)
        assert err.value.file == str(bad)


def test_point_count_mismatch_is_refused(tmp_path):
    text = _good(tmp_path).read_text()
    lines = text.splitlines(keepends=True)
    # record 7 of the first dataset: claim 10x the points the file holds
    lines[8] = lines[8][:10] + f"{2000:10d}" + lines[8][20:]
    bad = tmp_path / "count.uff"
    bad.write_text("".join(lines))
    with pytest.raises(InputError, match="header claims 2000 points, the file holds 200"):
        read_frf(bad)


@pytest.mark.parametrize("content,message", [
    (b"", "file is empty"),
    (b"\x00\xff\x13garbage" * 50, "no UFF dataset found"),
    (b"hello\nworld\n", "no UFF dataset found"),
])
def test_not_uff(tmp_path, content, message):
    bad = tmp_path / "x.uff"
    bad.write_bytes(content)
    with pytest.raises(InputError, match=message):
        read_frf(bad)


def test_unknown_units_and_format(tmp_path):
    path = pyuff_frf_file(tmp_path / "u.uff", F, H, num_type=1, num_label="furlong")
    with pytest.raises(InputError, match="unknown unit 'furlong'"):
        read_frf(path)
    path = pyuff_frf_file(tmp_path / "w.uff", F, H, num_type=12, num_label="N")
    with pytest.raises(InputError, match="unit 'N' is not a unit of acceleration"):
        read_frf(path)
    other = tmp_path / "x.xyz"
    other.write_text("x")
    with pytest.raises(InputError, match=r"unknown file format '.xyz'; readable: .uff"):
        read_frf(other)
    other = tmp_path / "x.mat"
    other.write_text("x")
    with pytest.raises(InputError, match=r"cannot be read as a MAT-file"):
        read_frf(other)
    with pytest.raises(InputError, match="is a directory, not a recording file"):
        read_frf(tmp_path)
    with pytest.raises(InputError, match="no such file"):
        read_frf(tmp_path / "missing.uff")


def test_uff_nan_and_non_increasing_lines(tmp_path):
    path = pyuff_frf_file(tmp_path / "n.uff", F, H)
    text = path.read_text().replace(path.read_text().splitlines()[14][:20], "                 nan", 1)
    bad = tmp_path / "nan.uff"
    bad.write_text(text)
    with pytest.raises(InputError, match="not finite"):
        read_frf(bad)
    f = F.copy()
    f[10] = f[9]
    h_uneven = pyuff.prepare_58(func_type=4, rsp_node=1, rsp_dir=3, ref_node=1, ref_dir=3,
                                abscissa_spacing=0, abscissa_spec_data_type=18,
                                ordinate_spec_data_type=8, orddenom_spec_data_type=13,
                                data=H, x=f)
    dup = tmp_path / "dup.uff"
    pyuff.UFF(str(dup)).write_sets([h_uneven], mode="add")
    with pytest.raises(InputError, match="not strictly increasing: line 11"):
        read_frf(dup)


def test_coherence_outside_unit_interval(tmp_path):
    path = pyuff_frf_file(tmp_path / "c.uff", F, H, coherence=np.full(F.size, 1.2))
    with pytest.raises(InputError, match=r"coherence 1.2 at line 1 .* outside \[0, 1\]"):
        read_frf(path)


def test_uneven_uff_lines_are_read(tmp_path):
    f = np.sort(np.concatenate([F, [5.0051, 5.0052]]))
    h = sdof_receptance(f, 5.0, 0.01)
    ds = pyuff.prepare_58(func_type=4, rsp_node=1, rsp_dir=3, ref_node=1, ref_dir=3,
                          abscissa_spacing=0, abscissa_spec_data_type=18,
                          ordinate_spec_data_type=8, orddenom_spec_data_type=13, data=h, x=f)
    path = tmp_path / "uneven.uff"
    pyuff.UFF(str(path)).write_sets([ds], mode="add")
    rec = read_frf(path)
    np.testing.assert_allclose(rec.freq_hz, f, rtol=1e-5)  # uneven abscissae are E13.5


# --- CSV -------------------------------------------------------------------------------------------

CSV_HEAD = "# response_unit: mm/s^2\n# reference_unit: N\n# averages: 4\n"


def test_csv_frf_round_trip(tmp_path):
    rec = FRFRecord(F, H, Channel("tip", "acceleration"), Channel("coil", "force"),
                    coherence=np.full(F.size, 0.97), n_averages=10, source="raw/x.uff",
                    settings={"date": "02-FEB-88"})
    path = tmp_path / "r.csv"
    path.write_text(csv_format.format_frf(rec))
    back = read_frf(path)
    np.testing.assert_array_equal(back.freq_hz, rec.freq_hz)
    np.testing.assert_array_equal(back.h, rec.h)
    np.testing.assert_array_equal(back.coherence, rec.coherence)
    assert back.form == "accelerance" and back.n_averages == 10
    assert back.origin == "raw/x.uff"


def _same_record(a, b):
    """Records equal in every field, arrays to the bit (a signed zero included)."""
    assert type(a) is type(b)
    for name in a.__dataclass_fields__:
        x, y = getattr(a, name), getattr(b, name)
        if isinstance(x, np.ndarray):
            assert x.dtype == y.dtype and x.shape == y.shape and x.tobytes() == y.tobytes(), name
        else:
            assert x == y, name


def test_canonical_numbers_are_what_the_text_reads_back_as(monkeypatch):
    """The campaign engine passes canonical()'s numbers instead of parsing its text again: the
    record must be the one the text alone gives, to the bit, for FRFs with and without coherence,
    of unspecified form, and time records (awkward doubles: subnormals, -0.0, 17 digits)."""
    from pipeline.io import read_canonical

    rng = np.random.default_rng(20261218)
    h = H * rng.lognormal(0, 3, F.size)
    h[3] = complex(-0.0, 5e-324)
    frfs = [FRFRecord(F, h, Channel("tip", "acceleration"), Channel("coil", "force"),
                      coherence=rng.uniform(0, 1, F.size), n_averages=10, source="raw/x.uff",
                      settings={"date": "02-FEB-88"}),
            FRFRecord(F, H, Channel("film", "unspecified"), Channel("drive", "unspecified"))]
    values = rng.normal(size=500) * 10.0 ** rng.integers(-300, 300, 500)
    times = [TimeRecord(t0_s=0.1, dt_s=1 / 2560, values=values, channel=Channel("tip", "velocity"),
                        source="raw/d.uff", dataset=2)]
    parsed = []
    for rec, kind in [(r, "frf") for r in frfs] + [(r, "time") for r in times]:
        text, numbers = csv_format.canonical(rec)
        assert text == csv_format.format_record(rec)
        parsed.append((read_canonical("b/x.csv", text, kind), text, kind, numbers))

    def unparsed(*args, **kwargs):
        raise AssertionError("the body was parsed although its numbers were given")

    monkeypatch.setattr(np, "loadtxt", unparsed)
    monkeypatch.setattr(delimited, "parse_rows", unparsed)
    for back, text, kind, numbers in parsed:
        _same_record(read_canonical("b/x.csv", text, kind, numbers), back)


def test_canonical_numbers_of_another_shape_are_parsed_instead():
    from pipeline.io import read_canonical

    rec = FRFRecord(F, H, Channel("tip", "acceleration"), Channel("coil", "force"))
    text, numbers = csv_format.canonical(rec)
    _same_record(read_canonical("b/x.csv", text, "frf", numbers[:-1]),
                 read_canonical("b/x.csv", text, "frf"))


def test_csv_frf_user_file_with_units_and_crlf(tmp_path):
    rows = "".join(f"{f},{h.real * 1e3},{h.imag * 1e3}\r\n" for f, h in zip(F, H))
    path = tmp_path / "u.csv"
    path.write_bytes(("\ufeff" + CSV_HEAD + "freq_hz,re,im\r\n" + rows).encode())
    rec = read_frf(path)
    assert rec.form == "accelerance" and rec.n_averages == 4 and rec.coherence is None
    np.testing.assert_allclose(rec.h, H, rtol=1e-12)


@pytest.mark.parametrize("text,message", [
    (CSV_HEAD + "freq,re\n1,2\n", "expected the frequency and one of"),
    (CSV_HEAD + "freq_hz,re,im,coh,coherence\n1,2,3,1,1\n", "both hold the coherence"),
    (CSV_HEAD + "freq_hz,re,im,phase\n1,2,3,4\n", "expected the frequency and one of"),
    (CSV_HEAD + "freq_hz,re,im,speed\n1,2,3,4\n", "FRF column 'speed' is none of"),
    (CSV_HEAD + "volume,re,im\n1,2,3\n", "first column is 'volume'"),
    (CSV_HEAD + "freq_hz,re,im\n1,2,3\n2,4\n", "line 6 has 2 fields, the header names 3"),
    (CSV_HEAD + "freq_hz,re,im\n1,2,3\n2,x,3\n", "line 6, column 're': 'x' is not a number"),
    (CSV_HEAD + "freq_hz,re,im\n1,2,3\n2,inf,3\n", "line 6, column 're': inf is not finite"),
    (CSV_HEAD + "freq_hz,re,im\n2,2,3\n1,2,3\n", "not strictly increasing"),
    (CSV_HEAD + "freq_hz,re,im,coherence\n1,2,3,0.5\n2,2,3,-0.1\n", "coherence -0.1 at line 2"),
    ("# response_unit: parsec\n# reference_unit: N\nfreq_hz,re,im\n1,2,3\n", "unknown unit"),
    ("# response_unit: m\nfreq_hz,re,im\n1,2,3\n2,3,4\n", "without '# reference_unit"),
    ("freq_hz,re [parsec/N],im\n1,2,3\n2,3,4\n", "not a ratio of known units"),
    ("freq_hz;mag;phase\n1;-2;3\n2;3;4\n", "magnitude -2.0 is negative"),
    ("1,2,3\n2,3,4\n", "line 1 holds numbers where a header line"),
    (CSV_HEAD, "no header line"),
    (CSV_HEAD + "freq_hz,re,im\n", "header but no data rows"),
    ("time_s,a_V\n0,1\n1,2\n3,3\n", "not evenly sampled"),
    ("time_s,a_V\n0.00,1\n0.01,2\n0.03,3\n0.04,3\n", "not evenly sampled"),
])
def test_csv_refusals(tmp_path, text, message):
    path = tmp_path / "bad.csv"
    path.write_text(text)
    with pytest.raises(InputError, match=message) as err:
        read_entries(path)
    assert err.value.file == str(path)


def test_csv_time_channels_are_datasets(tmp_path):
    t = np.arange(100) / 128
    body = "".join(f"{float(ti)!r},{float(np.sin(ti))!r},{float(np.cos(ti))!r}\n" for ti in t)
    path = tmp_path / "t.csv"
    path.write_text("time_s,act_V,tip_m_s2\n" + body)
    with pytest.raises(InputError, match="holds 2 time records"):
        read_time(path)
    rec = read_time(path, dataset=2)
    assert rec.channel.quantity == "acceleration" and rec.channel.name == "tip"
    assert rec.dt_s == pytest.approx(1 / 128, rel=1e-12)
    back = tmp_path / "back.csv"
    back.write_text(csv_format.format_time(rec))
    again = read_time(back)
    assert again.dt_s == rec.dt_s
    np.testing.assert_array_equal(again.values, rec.values)
    # a column's point ('# tip_node', '# tip_direction'), kept by the canonical CSV
    path.write_text("# tip_node: 7\n# tip_direction: -Z\ntime_s,act_V,tip_m_s2\n" + body)
    rec = read_time(path, dataset=2)
    assert (rec.channel.node, rec.channel.direction) == (7, -3)
    assert read_time(path, dataset=1).channel.node is None
    back.write_text(csv_format.format_time(rec))
    assert (read_time(back).channel.node, read_time(back).channel.direction) == (7, -3)


def test_records_are_read_only():
    rec = FRFRecord(F, H, Channel("a", "displacement"), Channel("b", "force"))
    with pytest.raises(ValueError):
        rec.h[0] = 0
    with pytest.raises(AttributeError):
        rec.freq_hz = F  # frozen dataclass


@pytest.mark.parametrize("body", [
    "0,1.5\n0.5,-2\n1,3e-3\n",  # plain: parsed in one pass
    "0,1.5\n\n0.5,-2\n1,3e-3\n",  # a blank line
    "0,1.5\n# a note\n0.5,-2\n1,3e-3\n",  # a comment row after the header
    '0,"1.5"\n0.5,-2\n1,3e-3\n',  # a quoted cell
    "0,1.5\r\n0.5,-2\r\n1,3e-3\r\n",  # CRLF
    " 0 , 1.5 \n0.5,-2\n1,3e-3",  # spaces, no final newline
    "0,1_5\n0.5,-2\n1,3e-3\n",  # a digit separator: float() reads 15, NumPy refuses
    "0,1.5\n,\n0.5,-2\n1,3e-3\n",  # a row of empty cells counts as blank
])
def test_csv_bulk_and_row_by_row_parses_agree(tmp_path, body):
    """The one-pass parse is taken only where it gives what the row-by-row parse gives."""
    path = tmp_path / "t.csv"
    path.write_text("# note: x\ntime_s,a_V\n" + body, newline="")
    settings, header, data = delimited.split_table(path)
    fast = data.numbers(header)
    slow = delimited.parse_rows(data.rows(), header)
    np.testing.assert_array_equal(fast, slow)
    assert fast.shape == (3, 2) and settings["note"] == "x"
    assert [data.lineno(i) for i in range(3)] == [r[0] for r in data.rows()]


@pytest.mark.parametrize("body,line", [("0,1\n1,2\n0.5,3\n", 5), ("0,1\n\n1,2\n0.5,3\n", 6)])
def test_csv_errors_name_the_line_either_way(tmp_path, body, line):
    path = tmp_path / "t.csv"
    path.write_text("# note: x\ntime_s,a_V\n" + body)
    with pytest.raises(InputError, match=f"time_s is not increasing at line {line}$"):
        read_entries(path)


def test_csv_long_record_is_read_in_one_pass(tmp_path):
    t = np.arange(200_000) / 1024.0
    v = np.sin(2 * np.pi * 3.0 * t)
    path = tmp_path / "long.csv"
    path.write_text(csv_format.format_time(TimeRecord(
        t0_s=0.0, dt_s=1 / 1024.0, values=v, channel=Channel("film", "voltage"), source="x")))
    settings, header, data = delimited.split_table(path)
    values = data.numbers(header)
    assert data._bulk and values.shape == (t.size, 2)
    np.testing.assert_array_equal(read_time(path).values, v)  # repr() round-trips exactly


@pytest.mark.parametrize("newline", ["\n", "\r\n"])
def test_csv_header_found_in_a_prefix_or_the_whole_file_alike(tmp_path, monkeypatch, newline):
    # a quoted comment that spans two lines, a blank line, then the header
    text = newline.join(["# a: 1", '"# b: two', 'lines"', "", "time_s,a_V", "0,1", "1,2", "2,4",
                         ""])
    path = tmp_path / "t.csv"
    path.write_bytes(("\ufeff" + text).encode())
    want = None
    for chars in (1 << 16, *range(1, len(text) + 2)):
        monkeypatch.setattr(delimited, "PREAMBLE_CHARS", chars)
        settings, header, data = delimited.split_table(path)
        got = (settings, header, data.numbers(header).tolist(), data.lineno(0))
        want = want or got
        assert got == want, chars
    assert want[1] == ["time_s", "a_V"] and want[3] == 5 and want[2][2] == [2.0, 4.0]
    assert want[0]["a"] == "1" and want[0]["b"].startswith("two")


def _frf_text(rows, fmt):
    return "".join(fmt(float(f), complex(h)) for f, h in rows)


@pytest.mark.parametrize("name,text", [
    ("comma, no units", "freq_hz,re,im\n" + _frf_text(zip(F, H), lambda f, h: f"{f!r},{h.real!r},{h.imag!r}\n")),
    ("semicolon, decimal comma", "Frequency [Hz];Real;Imag\n" + _frf_text(
        zip(F, H), lambda f, h: f"{f!r};{h.real!r};{h.imag!r}\n".replace(".", ","))),
    ("tab, mag/phase deg", "f\tmag\tphase [deg]\n" + _frf_text(
        zip(F, H), lambda f, h: f"{f!r}\t{abs(h)!r}\t{float(np.degrees(np.angle(h)))!r}\n")),
    ("spaces, dB and phase rad", "freq  mag_db  phase_rad\n" + _frf_text(
        zip(F, H), lambda f, h: f"{f!r}  {float(20 * np.log10(abs(h)))!r}  {float(np.angle(h))!r}\n")),
    ("complex column", "frequency,H\n" + _frf_text(zip(F, H), lambda f, h: f"{f!r},{h!r}\n")),
])
def test_csv_dialects_analyzers_write(tmp_path, name, text):
    path = tmp_path / "x.txt"
    path.write_text(text)
    rec = read_frf(path)
    assert rec.form == "unspecified"
    np.testing.assert_allclose(rec.freq_hz, F, rtol=1e-12)
    np.testing.assert_allclose(rec.h, H, rtol=1e-9, atol=1e-12 * np.abs(H).max())
    with pytest.raises(InputError, match=r"give its form \(--form receptance"):
        rec.require_form("the real part")
    assert rec.with_form("accelerance").form == "accelerance"
    assert read_frf(path, form="accelerance").form == "accelerance"  # the API's own form=


@pytest.mark.parametrize("header,sep,comma", [
    ("Frequency (Hz),Real Part,Imaginary Part", ",", False),
    ("freq_hz,H1_real,H1_imag", ",", False),
    ("Frequenz [Hz];Realteil;Imaginärteil", ";", True),  # a German export, decimal commas
])
def test_csv_frf_headers_as_analyzers_spell_them(tmp_path, header, sep, comma):
    """Real and imaginary parts spelt Real Part / Imaginary Part, H1_real / H1_imag, Realteil /
    Imaginärteil were refused (Real Part alone was accepted)."""
    rows = "".join(f"{float(f)!r}{sep}{float(h.real)!r}{sep}{float(h.imag)!r}\n"
                   for f, h in zip(F, H))
    path = tmp_path / "x.csv"
    path.write_text(header + "\n" + (rows.replace(".", ",") if comma else rows),
                    encoding="utf-8")
    rec = read_frf(path)
    np.testing.assert_allclose(rec.freq_hz, F, rtol=1e-12)
    np.testing.assert_allclose(rec.h, H, rtol=1e-9, atol=1e-12 * np.abs(H).max())


def test_an_uncommented_preamble_before_the_header_is_read_as_settings(tmp_path):
    """Analyzers' text exports start with lines such as ``Units: Ratio`` or ``Title:<tab>...``,
    uncommented: they are settings, as ``# key: value`` comments are (the first was read as the
    header and the file refused)."""
    rows = "".join(f"{float(f)!r},{float(h.real)!r},{float(h.imag)!r}\n" for f, h in zip(F, H))
    path = tmp_path / "x.txt"
    path.write_text("Title:\thammer test, point 7\nUnits: Ratio\nfreq_hz,re,im\n" + rows)
    rec = read_frf(path)
    assert rec.settings["title"] == "hammer test, point 7"
    np.testing.assert_allclose(rec.h, H, rtol=1e-9, atol=1e-12 * np.abs(H).max())


def test_csv_frf_units_from_the_header_and_latin1(tmp_path):
    rows = _frf_text(zip(F, H), lambda f, h: f"{f!r};{abs(h) / 9.80665!r};"
                     f"{float(np.degrees(np.angle(h)))!r}\n")
    path = tmp_path / "x.csv"
    path.write_bytes(("freq [Hz];Amplitude [g/N];Phase [°]\n" + rows).encode("cp1252"))
    rec = read_frf(path)
    assert rec.form == "accelerance" and rec.settings["encoding"] == "cp1252"
    np.testing.assert_allclose(rec.h, H, rtol=1e-9)
    with pytest.raises(InputError, match="contradicts the file"):
        rec.with_form("mobility")


def test_csv_time_without_units_and_with_rounded_times(tmp_path):
    fs = 1651.6  # a LabVIEW record: the step printed to 1 us
    t = np.arange(2000) / fs
    v = np.exp(-2 * t) * np.sin(2 * np.pi * 41 * t)
    path = tmp_path / "t.txt"
    path.write_text("Time\tvalue\n" + "".join(f"{ti:.6f}\t{float(vi)!r}\n" for ti, vi in zip(t, v)))
    rec = read_time(path)
    assert rec.channel.quantity == "unspecified" and rec.dt_s == pytest.approx(1 / fs, rel=1e-7)
    assert "printed to 1e-06 s" in rec.settings["dt_from"]
    path.write_text("t [ms],accel [g]\n" + "".join(f"{1e3 * ti:.3f},{float(vi)!r}\n" for ti, vi in zip(t, v)))
    rec = read_time(path)
    assert rec.channel.quantity == "acceleration" and rec.dt_s == pytest.approx(1 / fs, rel=1e-7)
    np.testing.assert_allclose(rec.values, v * 9.80665)


@pytest.mark.parametrize("fs,n", [(1024.0, 4000), (2048.0, 20000), (1651.6, 4000)])
def test_a_time_column_printed_to_6_decimals_is_read_at_its_rate(tmp_path, fs, n):
    """Times printed to 6 decimals at 1,024, 2,048 and 1,651.6 Hz (it was refused as "not evenly
    sampled (steps 0.000976..0.000977 s)": the fitted line's own error put the residuals 3e-4 of
    the rounding step above its half); a time column off its grid by 10 % of a step is not."""
    t = np.arange(n) / fs
    v = np.exp(-2 * t) * np.sin(2 * np.pi * 41 * t)
    path = tmp_path / "t.csv"
    path.write_text("time_s,acc_V\n" + "".join(f"{ti:.6f},{vi:.6f}\n" for ti, vi in zip(t, v)))
    rec = read_time(path)
    assert rec.dt_s == pytest.approx(1 / fs, rel=1e-7)
    t[n // 2:] += 0.1 / fs
    path.write_text("time_s,acc_V\n" + "".join(f"{ti:.6f},{vi:.6f}\n" for ti, vi in zip(t, v)))
    with pytest.raises(InputError, match="not evenly sampled"):
        read_time(path)


def test_mat_files_dewesoft_and_generic(tmp_path):
    """A Dewesoft-style export (amplitude and phase in radians on their own abscissae, a
    coherence paired by the channel pair, from 0 Hz) and generic variables."""
    from scipy.io import savemat

    f = np.concatenate([[0.0], F])
    h = np.concatenate([[0.5 + 0j], H])
    coh = np.full(f.size, 0.99)
    pair = "2Zplus_1Zplus"
    savemat(tmp_path / "dewe.mat", {
        f"Data1_X_MT_FRF_H1_{pair}_Ampl": f.astype(np.float32), f"Data1_MT_FRF_H1_{pair}_Ampl":
        np.abs(h).astype(np.float32), f"Data1_X_MT_FRF_H1_{pair}_Phase": f.astype(np.float32),
        f"Data1_MT_FRF_H1_{pair}_Phase": np.angle(h).astype(np.float32),
        f"Data1_X_MT_Coherence_{pair}": f.astype(np.float32),
        f"Data1_MT_Coherence_{pair}": coh.astype(np.float32), "Sample_rate": 1000.0})
    rec = read_frf(tmp_path / "dewe.mat")
    assert rec.form == "unspecified" and rec.coherence is not None
    assert rec.settings["phase_unit_assumed"].startswith("rad")
    np.testing.assert_allclose(rec.h[1:], H, rtol=2e-6)
    assert rec.with_form("accelerance").without_dc()[0].freq_hz[0] == pytest.approx(F[0], rel=1e-6)
    savemat(tmp_path / "gen.mat", {"freq": F, "H": H, "coh": np.full(F.size, 0.9),
                                   "units": "m/s^2/N"})
    rec = read_frf(tmp_path / "gen.mat")
    assert rec.form == "accelerance"
    np.testing.assert_allclose(rec.h, H)
    savemat(tmp_path / "time.mat", {"t": np.arange(100) / 50.0, "x": np.sin(np.arange(100.0))})
    assert read_time(tmp_path / "time.mat").dt_s == pytest.approx(0.02)
    savemat(tmp_path / "none.mat", {"a": np.ones(3)})
    with pytest.raises(InputError, match="holds no FRF or time record the pipeline recognises"):
        read_frf(tmp_path / "none.mat")


def test_mat_signals_in_nested_structs_and_struct_arrays(tmp_path):
    """Issue 35: signals in nested structs (s.Out.Time, s.Out.Acc) were refused, though the
    refusal listed the variables. Every struct level is searched, each signal named by its
    path; an FRF in a struct keeps the units stated beside it."""
    from scipy.io import savemat

    t = np.arange(2048) / 512.0
    acc = np.exp(-2.5 * t) * np.sin(2 * np.pi * 8 * t)
    savemat(tmp_path / "nested.mat", {"s": {"Out": {"Time": t, "Acc": acc}, "In": {"id": "x"}}})
    (entry,) = read_entries(tmp_path / "nested.mat")
    rec = entry.record
    assert rec.channel.name == "s.Out.Acc" and rec.dt_s == pytest.approx(1 / 512.0)
    np.testing.assert_array_equal(rec.values, acc)
    savemat(tmp_path / "runs.mat", {"runs": np.array([{"t": t, "y": acc}, {"t": t, "y": 2 * acc}],
                                                     dtype=object)})
    names = [e.record.channel.name for e in read_entries(tmp_path / "runs.mat")]
    assert names == ["runs(1).y", "runs(2).y"]
    assert read_time(tmp_path / "runs.mat", dataset=2).values[100] == 2 * acc[100]
    savemat(tmp_path / "frf.mat", {"test": {"freq": F, "H": H, "units": "m/s^2/N"}})
    assert read_frf(tmp_path / "frf.mat").form == "accelerance"
    savemat(tmp_path / "none.mat", {"s": {"Out": {"a": np.ones(3)}}})
    with pytest.raises(InputError, match=r"\(variables: s\.Out\.a\)"):
        read_frf(tmp_path / "none.mat")


def test_lvm_with_decimal_commas_and_an_unknown_unit(tmp_path):
    head = ("LabVIEW Measurement\t\nWriter_Version\t2\nSeparator\tTab\nDecimal_Separator\t,\n"
            "X_Columns\tOne\n***End_of_Header***\t\n\t\nChannels\t2\t\nSamples\t64\t64\t\n"
            "Y_Unit_Label\tV\tfurlong\t\nX_Dimension\tTime\tTime\t\nX0\t0\t0\t\n"
            "Delta_X\t0,01\t0,01\t\n***End_of_Header***\t\t\nX_Value\tdrive\tfoo\tComment\n")
    rows = "".join(f"{k * 0.01:.2f}\t{np.sin(k):.6f}\t{k}\n".replace(".", ",") for k in range(64))
    path = tmp_path / "x.lvm"
    path.write_text(head + rows)
    entries = read_entries(path)
    assert entries[0].kind == "time" and entries[0].record.unit == "V"
    assert entries[0].record.dt_s == pytest.approx(0.01)
    assert entries[1].kind == "unreadable" and "furlong" in entries[1].error
    with pytest.raises(InputError, match="dataset 2: Y_Unit_Label of channel 'foo'"):
        read_time(path, dataset=2)


def test_a_corrupt_mat_element_is_refused_not_a_crash(tmp_path):
    """scipy's reader crashed the process (segmentation fault) on this file, found by fuzzing:
    a data element whose type the format does not define. The structure check refuses it."""
    import io as _io

    from scipy.io import savemat

    f = np.linspace(0.0, 50.0, 64)
    buf = _io.BytesIO()
    savemat(buf, {"Data1_X_MT_FRF_H1_2Zplus_1Zplus_Ampl": f,
                  "Data1_MT_FRF_H1_2Zplus_1Zplus_Ampl": 1 / (1 + (f - 20) ** 2)})
    data = bytearray(buf.getvalue())
    data[825] ^= 128  # the second array's data type 9 (double) becomes 32777
    path = tmp_path / "corrupt.mat"
    path.write_bytes(bytes(data))
    with pytest.raises(InputError, match="element at byte 824 has data type 32777"):
        read_frf(path)
