"""Write the bad-input corpus of this folder (run from the repository root; the files are
committed, so this only documents how each was made): `python tests/data/bad/make_corpus.py`."""

from __future__ import annotations

import shutil
from pathlib import Path

import numpy as np
import pyuff

HERE = Path(__file__).resolve().parent
ROOT = HERE.parents[2]
F = 4.0 + 0.01 * np.arange(200)
W = 2 * np.pi * F
H = 1.0 / ((2 * np.pi * 5) ** 2 - W ** 2 + 2j * 0.01 * 2 * np.pi * 5 * W)


def frf_sets(binary=0, h=H, x=F, spacing=1, coherence=None, num=(12, "m/s^2"), den=(13, "N"),
             ord_real=False):
    common = dict(binary=binary, rsp_node=2, rsp_dir=3, ref_node=1, ref_dir=3,
                  abscissa_spacing=spacing, abscissa_spec_data_type=18,
                  abscissa_axis_units_lab="Hz", id2="averages=10", x=np.asarray(x, dtype=float))
    data = np.abs(h) if ord_real else h
    sets = [pyuff.prepare_58(func_type=4, data=data, ordinate_spec_data_type=num[0],
                             ordinate_axis_units_lab=num[1], orddenom_spec_data_type=den[0],
                             orddenom_axis_units_lab=den[1], **common)]
    if coherence is not None:
        sets.append(pyuff.prepare_58(func_type=6, data=coherence, ordinate_spec_data_type=1,
                                     ordinate_axis_units_lab="1", orddenom_spec_data_type=0,
                                     **common))
    return sets


def write(name, sets):
    path = HERE / name
    path.unlink(missing_ok=True)
    pyuff.UFF(str(path)).write_sets(sets, mode="add")
    return path


def main():
    good = write("good.uff", frf_sets(coherence=np.full(F.size, 0.99)))
    good_b = write("good_58b.uff", frf_sets(binary=1))
    data, data_b = good.read_bytes(), good_b.read_bytes()
    (HERE / "uff_truncated_header.uff").write_bytes(data[:400])
    (HERE / "uff_truncated_data.uff").write_bytes(data[:len(data) // 3])
    (HERE / "uff_58b_truncated_header.uff").write_bytes(data_b[:300])
    (HERE / "uff_58b_truncated_data.uff").write_bytes(data_b[:len(data_b) // 2])
    lines = data.decode().splitlines(keepends=True)
    claimed = list(lines)
    claimed[8] = claimed[8][:10] + f"{2000:10d}" + claimed[8][20:]
    (HERE / "uff_claims_more_points.uff").write_text("".join(claimed))
    absurd = list(lines)
    absurd[8] = absurd[8][:10] + f"{999999999:10d}" + absurd[8][20:]
    (HERE / "uff_absurd_count.uff").write_text("".join(absurd))
    nan = list(lines)
    nan[14] = "                 nan" + nan[14][20:]
    (HERE / "uff_nan.uff").write_text("".join(nan))
    psd = pyuff.prepare_58(func_type=9, rsp_node=2, rsp_dir=3, ref_node=2, ref_dir=3,
                           abscissa_spacing=1, abscissa_spec_data_type=18,
                           ordinate_spec_data_type=12, orddenom_spec_data_type=0,
                           data=np.abs(H) ** 2, x=F)
    write("uff_psd.uff", [psd])
    t = np.arange(512) / 256
    time_set = pyuff.prepare_58(binary=1, func_type=1, rsp_node=1, rsp_dir=0, ref_node=0,
                                ref_dir=0, abscissa_spacing=1, abscissa_spec_data_type=17,
                                abscissa_axis_units_lab="s", ordinate_spec_data_type=1,
                                ordinate_axis_units_lab="V", orddenom_spec_data_type=0,
                                data=np.sin(2 * np.pi * 5 * t), x=t)
    write("uff_time_record.uff", [time_set])
    f_dup = F.copy()
    f_dup[10] = f_dup[9]
    write("uff_duplicated_frequency.uff", frf_sets(x=f_dup, spacing=0))
    write("uff_coherence_above_one.uff", frf_sets(coherence=np.full(F.size, 1.2)))
    write("uff_unknown_unit.uff", frf_sets(num=(1, "furlong")))
    write("uff_unit_of_wrong_quantity.uff", frf_sets(num=(12, "N")))
    write("uff_real_valued_frf.uff", frf_sets(ord_real=True))
    rng = np.random.default_rng(58)
    (HERE / "uff_random_bytes.uff").write_bytes(rng.integers(0, 256, 4096, dtype=np.uint8)
                                                .tobytes())
    (HERE / "empty.uff").write_bytes(b"")
    (HERE / "unknown_format.mat").write_bytes(b"MATLAB 5.0 MAT-file")  # truncated
    (HERE / "unknown_format.xyz").write_bytes(b"MATLAB 5.0 MAT-file")
    head = "# response_unit: m/s^2\n# reference_unit: N\n"
    rows = "".join(f"{float(f)!r},{float(h.real)!r},{float(h.imag)!r}\n" for f, h in zip(F, H))
    (HERE / "csv_no_units.csv").write_text("freq_hz,re,im\n" + rows)
    (HERE / "csv_missing_column.csv").write_text(head + "freq_hz,re\n1.0,2.0\n")
    (HERE / "csv_extra_column.csv").write_text(head + "freq_hz,re,im,coherence,phase\n1,2,3,1,0\n")
    (HERE / "csv_misnamed_column.csv").write_text(head + "volume,re,im\n1,2,3\n")
    (HERE / "csv_not_a_number.csv").write_text(head + "freq_hz,re,im\n1,2,3\n2,abc,3\n")
    (HERE / "csv_infinite.csv").write_text(head + "freq_hz,re,im\n1,2,3\n2,inf,3\n")
    (HERE / "csv_unknown_unit.csv").write_text("# response_unit: parsec\n# reference_unit: N\n"
                                               "freq_hz,re,im\n1,2,3\n")
    (HERE / "csv_time_uneven.csv").write_text("time_s,film_V\n0.0,1\n0.1,2\n0.3,3\n")
    noise = rng.standard_normal(1536)
    (HERE / "decay_noise_only.csv").write_text(
        "time_s,film_V\n" + "".join(f"{k / 128!r},{float(v)!r}\n" for k, v in enumerate(noise)))
    base = ("BEGIN BULK\nGRID    1               0.0     0.0     0.0             345\n"
            "GRID    2               0.1     0.0     0.0             345\n"
            "CBAR    1       10      1       2       0.      0.      1.\n"
            "PBAR    10      20      1.0-5   1.0-10  2.0-11\n"
            "MAT1    20      2.1+11          .3      7800.\nSPC1    1       126     1\nENDDATA\n")
    (HERE / "bdf_unsupported_card.bdf").write_text(base.replace("SPC1    1       126     1",
                                                                "CQUAD4  1       126     1"))
    (HERE / "bdf_dangling_reference.bdf").write_text(base.replace("CBAR    1       10",
                                                                  "CBAR    1       11"))
    (HERE / "bdf_malformed_field.bdf").write_text(base.replace("MAT1    20      2.1+11",
                                                               "MAT1    20      abc"))
    manifest = (ROOT / "raw/experiments.toml").read_text()
    minimal = ('[campaign]\ntitle = "a bad campaign"\n\n[[experiment]]\nid = "x"\nsection = "5.1"\n'
               'title = "x"\nmode = 1\n\n[[experiment.recording]]\ncondition = "uncontrolled"\n'
               'kind = "frf"\nfile = "{file}"\nmethod = "real-part"\nband_hz = [4.85, 5.12]\n')
    deep = "[" * 1000 + "]" * 1000  # tomllib recurses once per level: RecursionError
    for name, file, extra in (("manifest_missing_file", "5.1/lost.uff", ""),
                              ("manifest_outside_campaign", "../good.uff", ""),
                              ("manifest_too_deep", "5.1/lost.uff", f"nested = {deep}\n"),
                              ("manifest_reserved_id", "5.1/lost.uff", ""),
                              ("manifest_names_a_folder", "data.uff", "")):
        folder = HERE / name
        shutil.rmtree(folder, ignore_errors=True)
        folder.mkdir()
        text = minimal.replace("{file}", file) + extra
        if name == "manifest_reserved_id":
            text = text.replace('id = "x"', 'id = "campaign.json"')
        (folder / "experiments.toml").write_text(text)
    (HERE / "manifest_names_a_folder/data.uff").mkdir()
    (HERE / "manifest_names_a_folder/data.uff/README.md").write_text("a folder, not a UFF file\n")
    (HERE / "uff_trailing_nul.uff").write_bytes((HERE / "good.uff").read_bytes() + bytes(1024))
    params = (ROOT / "raw/5.2/smart_components.toml").read_text()
    t52 = manifest[manifest.index('[[experiment]]\nid = "5.2-smart-components"'):]
    t52 = t52[:t52.index("\n[[experiment]]", 10)] if "\n[[experiment]]" in t52[10:] else t52
    for name, old, new in (
            ("params_missing_key", 'g31_m2_C = { value = 216e-3, printed = "216 x 10^-3", '
             'source = "Table 5-2 (approximately)" }\n', ""),
            ("params_non_physical", "E_pa = { value = 210e9,", "E_pa = { value = -210e9,"),
            ("params_too_deep", "[beam]", f"nested = {deep}\n[beam]")):
        folder = HERE / name
        shutil.rmtree(folder, ignore_errors=True)
        (folder / "5.2").mkdir(parents=True)
        (folder / "5.2/smart_components.toml").write_text(params.replace(old, new, 1))
        (folder / "experiments.toml").write_text(manifest[:manifest.index("[[experiment]]")] + t52)


if __name__ == "__main__":
    main()
