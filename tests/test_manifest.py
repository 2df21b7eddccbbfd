"""The campaign manifest: what it must hold, and paths kept inside the campaign folder."""

from __future__ import annotations

import os
import re
import shutil

import pytest

from pipeline import manifest
from pipeline.cli import main
from pipeline.errors import InputError

from conftest import ROOT

GOOD = (ROOT / "raw/experiments.toml").read_text()


@pytest.fixture
def campaign(tmp_path):
    for folder in ("4", "5.1", "5.2", "6.3", "fe"):
        shutil.copytree(ROOT / "raw" / folder, tmp_path / folder)
    return tmp_path


def _write(campaign, text):
    path = campaign / "experiments.toml"
    path.write_text(text)
    return path


def test_shipped_manifest_loads():
    m = manifest.load(ROOT / "raw/experiments.toml")
    keys = [r.key for e in m.experiments for r in e.recordings]
    assert "5.1-component-mode1/uncontrolled.frf" in keys
    assert "5.1-component-mode2/controlled.actuator" in keys
    assert len(m.table_inputs("5-1")) == 6
    for exp in m.experiments:
        for name, p in exp.parameters.items():
            assert p["source"], name


@pytest.mark.parametrize("old,new,message", [
    ('file = "5.1/mode1_uncontrolled.uff"', 'file = "../mode1_uncontrolled.uff"',
     "must be a path inside the campaign folder"),
    ('file = "5.1/mode1_uncontrolled.uff"', 'file = "/etc/passwd"',
     "must be a path inside the campaign folder"),
    ('file = "5.1/mode1_uncontrolled.uff"', 'file = "5.1/missing.uff"', "does not exist"),
    ('file = "5.1/mode1_uncontrolled.uff"', 'file = "5.1/mode1\\u0000.uff"',
     "holds a NUL character"),  # TOML allows the escape; no file system takes the name
    ("band_hz = [4.85, 5.12]", "band_hz = [5.12, 4.85]", "not an increasing pair"),
    ("band_hz = [4.85, 5.12]", 'band_hz = "4.85-5.12"', "is not a list"),
    ('method = "real-part"', 'method = "peak-to-peak"', "does not reduce a frf record"),
    ('condition = "uncontrolled"', 'condition = "open loop"', "must be a simple name"),
    ('id = "5.1-component-mode2"', 'id = "5.1-component-mode1"', "appears twice"),
    ('id = "5.1-component-mode2"', 'id = "../../escape"', "the id must be a simple name"),
    ('id = "5.1-component-mode2"', 'id = "mode 2"', "the id must be a simple name"),
    ('id = "5.1-component-mode2"', 'id = "a\\u0000b"', "the id must be a simple name"),
    ("[campaign]", "[campaign_]", "missing key 'campaign'"),
    ("mode = 1", 'mode = "first"', "mode = 'first' is not a int"),
    ("sweep_rate_hz_s = { value = 0.05, source = \"thesis line 832\" }",
     "sweep_rate_hz_s = 0.05", "needs a value and a source"),
    ("[[experiment]]", "[[experiment]", "not valid TOML"),
    ('condition = "model"\nkind = "deck"', 'condition = "controlled"\nkind = "deck"',
     "a deck is recorded under the condition 'model'"),
    ('condition = "uncontrolled"\nkind = "frf"', 'condition = "model"\nkind = "frf"',
     "a frf is not recorded under the condition 'model'"),
    ('kind = "frf"\nfile = "5.1/mode1_uncontrolled.uff"',
     'kind = "time-frf"\nfile = "5.1/mode1_uncontrolled.uff"', "missing key 'input'"),
    ('kind = "frf"\nfile = "5.1/mode1_uncontrolled.uff"',
     'kind = "time-frf"\ninput = "force"\noutput = "tip"\nfrf = { segment = 2 }\n'
     'file = "5.1/mode1_uncontrolled.uff"', "frf.segment is not one of estimator, window"),
    ('kind = "frf"\nfile = "5.1/mode1_uncontrolled.uff"',
     'kind = "time-frf"\ninput = "force"\noutput = "tip"\nfrf = { overlap = "half" }\n'
     'file = "5.1/mode1_uncontrolled.uff"', "frf.overlap = 'half' is not a number"),
    ('kind = "frf"\nfile = "5.1/mode1_uncontrolled.uff"',
     'kind = "time-frf"\ninput = "force"\noutput = "tip"\nfrf = { df_hz = 1, segment_s = 1 }'
     '\nfile = "5.1/mode1_uncontrolled.uff"', "give frf.df_hz or frf.segment_s, not both"),
    # misspelt keys were ignored (a fit with one mode, the default band, without a word)
    ('method = "real-part"', 'method = "real-part"\nmode = 2',
     r"recording 1: unknown key 'mode' \(did you mean 'modes'\?\)"),
    ("band_hz = [4.85, 5.12]", "band_hz = [4.85, 5.12]\nbandhz = [4.85, 5.12]",
     r"unknown key 'bandhz' \(did you mean 'band_hz'\?\)"),
    ("mode = 1", "mode = 1\ntitel = 'x'", r"unknown key 'titel' \(did you mean 'title'\?\)"),
    ("[campaign]", "[campaign]\nowner = 'lab'", r"\[campaign\]: unknown key 'owner' \(keys: title\)"),
])
def test_manifest_refusals(campaign, capsys, old, new, message):
    assert old in GOOD
    path = _write(campaign, GOOD.replace(old, new, 1))
    with pytest.raises(InputError, match=message) as err:
        manifest.load(path)
    assert err.value.file == str(path)
    build = campaign / "_build"
    assert main(["reduce", str(campaign), "--build", str(build)]) == 2
    err_line = capsys.readouterr().err.strip()
    assert err_line.startswith(f"error: {path}: ") and "\n" not in err_line
    assert not build.exists()


def test_link_out_of_the_campaign_is_refused(campaign, tmp_path_factory):
    outside = tmp_path_factory.mktemp("outside") / "x.uff"
    shutil.copy(ROOT / "raw/5.1/mode1_uncontrolled.uff", outside)
    (campaign / "5.1/mode1_uncontrolled.uff").unlink()
    os.symlink(outside, campaign / "5.1/mode1_uncontrolled.uff")
    with pytest.raises(InputError, match="leads outside the campaign folder"):
        manifest.load(_write(campaign, GOOD))


def test_a_folder_linked_out_of_the_campaign_is_refused(campaign, tmp_path_factory):
    """Folders are resolved once each: a folder that is a link leading out of the campaign is
    refused as a file link is."""
    outside = tmp_path_factory.mktemp("outside_folder") / "5.1"
    shutil.copytree(campaign / "5.1", outside)
    shutil.rmtree(campaign / "5.1")
    os.symlink(outside, campaign / "5.1")
    with pytest.raises(InputError, match="leads outside the campaign folder"):
        manifest.load(_write(campaign, GOOD))


@pytest.mark.parametrize("written", ["5.1/mode1_uncontrolled.uff", "./5.1//mode1_uncontrolled.uff",
                                     "5.1/./mode1_uncontrolled.uff/"])
@pytest.mark.parametrize("here", [False, True])
def test_a_recordings_path_is_its_folder_joined_as_pathlib_joins(campaign, monkeypatch, written,
                                                                  here):
    """A recording's path is a string (no Path, interning its parts, per recording), the same
    text as ``str(campaign / file)``: redundant separators and ``.`` dropped, and a manifest in
    the working folder (campaign ``.``) adds no ``./``; a link inside the campaign is kept as
    named."""
    from pathlib import Path

    text = GOOD.replace('file = "5.1/mode1_uncontrolled.uff"', f'file = "{written}"', 1)
    path = _write(campaign, text)
    if here:
        monkeypatch.chdir(campaign)
        path = Path(path.name)
    rec = manifest.load(path).recording("5.1-component-mode1/uncontrolled.frf")
    assert isinstance(rec.path, str) and rec.path == str(path.parent / written)
    assert rec.path == ("" if here else f"{campaign}/") + "5.1/mode1_uncontrolled.uff"
    os.symlink("mode1_uncontrolled.uff", campaign / "5.1/linked.uff")
    _write(campaign, text.replace(written, "5.1/linked.uff"))
    linked = manifest.load(path).recording("5.1-component-mode1/uncontrolled.frf")
    assert linked.path == ("" if here else f"{campaign}/") + "5.1/linked.uff"


def test_the_plan_names_every_recording_and_the_table(campaign, capsys):
    path = _write(campaign, GOOD)
    assert main(["manifest", str(path), "--build", "B"]) == 0
    text = capsys.readouterr().out
    assert (f"5.1-component-mode1/uncontrolled.frf: real-part of {campaign}/5.1/"
            "mode1_uncontrolled.uff -> B/5.1-component-mode1/uncontrolled.frf.csv, "
            "B/5.1-component-mode1/uncontrolled.frf.json") in text
    assert "table 5-1: from 6 results" in text


def test_one_experiment_read_alone_is_what_the_whole_manifest_says(campaign):
    path = _write(campaign, GOOD)
    full = manifest.load(path)
    for exp in full.experiments:
        part = manifest.load_experiment(path, exp.id)
        assert part.title == full.title
        assert [e.id for e in part.experiments] == [exp.id]  # the others were not parsed
        assert part.experiment(exp.id) == exp


@pytest.mark.parametrize("edit", [
    lambda t: t.replace('title = "', 'title = """', 1).replace('"\n', '"""\n', 1),  # multi-line
    lambda t: t + '\n[[experiment]]\nid = "5.1-component-mode1"\n',  # the id twice
    lambda t: t.replace("[[experiment]]", "[[ experiment ]]  # spaced", 1),
    lambda t: t.replace('[campaign]', '[campaign]\nid = "5.1-component-mode1"', 1),
])
def test_where_the_text_cannot_be_cut_safely_the_whole_manifest_is_read(campaign, edit,
                                                                          monkeypatch):
    path = _write(campaign, edit(GOOD))
    calls = []
    real = manifest.load
    monkeypatch.setattr(manifest, "load", lambda p: calls.append(p) or real(p))
    try:
        want = real(path).experiment("5.1-component-mode1")
    except InputError as err:  # the whole manifest is wrong: the same error either way
        with pytest.raises(InputError, match=re.escape(err.message)):
            manifest.load_experiment(path, "5.1-component-mode1")
        return
    got = manifest.load_experiment(path, "5.1-component-mode1").experiment("5.1-component-mode1")
    assert got == want
    assert calls or "spaced" in path.read_text()  # a spaced header still cuts exactly


def test_a_stage_reads_its_recording_without_the_rest_of_the_campaign(campaign, capsys):
    """A defect in another experiment is `pipeline manifest`'s to report, not every stage's."""
    broken = GOOD + '\n[[experiment]]\nid = "extra"\nsection = "x"\ntitle = "x"\nmode = 1\n' \
        '[[experiment.recording]]\ncondition = "uncontrolled"\nkind = "frf"\n' \
        'file = "5.1/missing.uff"\nmethod = "fit"\nband_hz = [1.0, 2.0]\n'
    path = _write(campaign, broken)
    with pytest.raises(InputError, match="missing.uff"):
        manifest.load(path)
    key = "5.1-component-mode1/uncontrolled.frf"
    code = main(["damping", str(campaign / "5.1/mode1_uncontrolled.uff"), "--manifest", str(path),
                 "--recording", key, "--json"])
    assert code == 0 and '"zeta"' in capsys.readouterr().out
    code = main(["damping", str(campaign / "5.1/mode1_uncontrolled.uff"), "--manifest", str(path),
                 "--recording", "extra/uncontrolled.frf"])
    assert code == 2 and "missing.uff" in capsys.readouterr().err
    # a key the manifest does not have: the whole manifest is read, for its errors and its keys
    code = main(["damping", str(campaign / "5.1/mode1_uncontrolled.uff"), "--manifest", str(path),
                 "--recording", "nowhere/uncontrolled.frf"])
    assert code == 2 and "missing.uff" in capsys.readouterr().err
    path = _write(campaign, GOOD)
    code = main(["damping", str(campaign / "5.1/mode1_uncontrolled.uff"), "--manifest", str(path),
                 "--recording", "nowhere/uncontrolled.frf"])
    err = capsys.readouterr().err
    assert code == 2 and "no recording 'nowhere/uncontrolled.frf'; the manifest has: " in err
    assert "6.1-nastran-modal/model.deck" in err  # keys of every experiment


def _whole(path):
    """The manifest from the whole file parsed at once (what block-wise reading must equal)."""
    from pipeline.io.toml import read_toml

    return manifest.checked(read_toml(path, "manifest"), path)


def test_block_wise_reading_gives_the_whole_files_manifest(campaign):
    """load parses the manifest one [[experiment]] block at a time (a 10^5-recording campaign's
    parsed TOML would take several times the memory of its objects); the result is the
    manifest the whole file gives, and the names every recording repeats are shared."""
    path = _write(campaign, GOOD)
    m = manifest.load(path)
    assert m == _whole(path)
    conditions = {id(r.condition) for e in m.experiments for r in e.recordings
                  if r.condition == "uncontrolled"}
    assert len(conditions) == 1


@pytest.mark.parametrize("edit, expect", [
    # a table after the experiments: a block does not stand on its own
    (lambda t: t.replace('[campaign]\n', '') + '\n[campaign]\ntitle = "at the end"\n', None),
    # a multi-line string: the cut might fall inside it
    (lambda t: re.sub(r'(\[campaign\]\n)title = "[^"]*"', r'\1title = """two\nlines"""', t, count=1),
     None),
    # a TOML error in the last block: the whole file's error, with its line number
    (lambda t: t + "\n[[experiment]]\nid = \n", r"not valid TOML .*line \d+"),
])
def test_block_wise_reading_falls_back_to_the_whole_file(campaign, edit, expect):
    path = _write(campaign, edit(GOOD))
    if expect is None:
        assert manifest.load(path) == _whole(path)
    else:
        with pytest.raises(InputError, match=expect):
            manifest.load(path)


def test_every_problem_is_listed_at_once_with_its_line(campaign):
    """A new manifest is corrected in one round: three problems in two experiments, each named
    with the line of its recording or experiment header, in one error."""
    text = GOOD.replace('condition = "uncontrolled"', 'condition = "open loop"', 1)
    text = text.replace('role = "actuator"\n', 'role = "actuator"\nmodes = 0\n', 1)
    text = text.replace('id = "5.1-component-mode2"', 'id = "5.1-component-mode1"', 1)
    path = _write(campaign, text)
    with pytest.raises(InputError) as err:
        manifest.load(path)
    msg = err.value.message
    assert msg.startswith("3 problems: "), msg
    lines = text.splitlines()
    for part in msg.split(": ", 1)[1].split("; line "):
        number = int(part.removeprefix("line ").split(":")[0])
        assert lines[number - 1].strip().startswith("[["), (number, lines[number - 1])
    assert "must be a simple name" in msg and "modes = 0" in msg and "appears twice" in msg


def test_a_mistake_repeated_over_many_recordings_lists_the_first_problems(campaign):
    """One error line stays readable: the first MAX_LISTED problems, and how many more."""
    from pipeline.manifest.check import MAX_LISTED

    block = GOOD.split("[[experiment.recording]]")[1]
    text = GOOD.replace("[[experiment.recording]]", "".join(
        "[[experiment.recording]]" + block.replace('condition = "uncontrolled"',
                                                   f'condition = "c{k} x"') for k in range(60))
        + "[[experiment.recording]]", 1)
    path = _write(campaign, text)
    with pytest.raises(InputError) as err:
        manifest.load(path)
    msg = err.value.message
    n = int(msg.split(" problems: ")[0])
    assert n >= 60 and msg.count("must be a simple name") == MAX_LISTED
    assert msg.endswith(f"; and {n - MAX_LISTED} more (fix these, then run again to see the rest)")


def test_free_condition_names_and_optional_section_and_mode(campaign):
    """A user's manifest names its own conditions (not only uncontrolled/controlled) and may
    leave out the thesis's section and mode number; a time record without a role says so."""
    text = GOOD.replace('condition = "uncontrolled"', 'condition = "open-loop"')
    text = "\n".join(line for line in text.splitlines()
                      if not line.startswith(("section = ", "mode = ")))
    m = manifest.load(_write(campaign, text))
    assert any(r.condition == "open-loop" for e in m.experiments for r in e.recordings)
    assert all(e.section == "" and e.mode == 1 for e in m.experiments)
    no_role = GOOD.replace('role = "actuator"\n', "", 1)
    with pytest.raises(InputError, match="a time record needs a role"):
        manifest.load(_write(campaign, no_role))


def test_a_large_campaigns_experiments_are_kept_on_disk_and_read_back_whole(tmp_path,
                                                                           monkeypatch):
    """Past store.IN_MEMORY experiments the checked experiments go to an anonymous temporary
    file (a campaign of 10^5 recordings would hold a kilobyte of objects per recording): the
    sequence read back equals the whole file's manifest, item by item, in nested loops, by
    index and slice, and pickles as the tuple it stands for."""
    import pickle

    from pipeline.bench import campaign as synthetic
    from pipeline.manifest import store

    monkeypatch.setattr(store, "IN_MEMORY", 4)
    monkeypatch.setattr(store, "CHUNK_BYTES", 900)  # several chunks per iteration
    path = synthetic.write(tmp_path / "campaign", 11, decay_samples=64)
    m = manifest.load(path)
    whole = _whole(path)
    assert isinstance(m.experiments, store.Spilled) and len(m.experiments) == 11
    assert m == whole and m.experiments == whole.experiments
    assert [e.id for e in m.experiments] == [f"run-{k:04d}" for k in range(11)]
    pairs = [(a.id, b.id) for a in m.experiments for b in m.experiments]
    assert len(pairs) == 121 and pairs[12] == ("run-0001", "run-0001")
    assert m.experiments[-1] == whole.experiments[-1] and m.experiments[3:6] == \
        whole.experiments[3:6]
    with pytest.raises(IndexError):
        m.experiments[11]
    back = pickle.loads(pickle.dumps(m))
    assert isinstance(back.experiments, tuple) and back == whole
    assert m.recording("run-0007/uncontrolled.decay") == \
        whole.recording("run-0007/uncontrolled.decay")
    # a TOML date in the last experiment's parameters (marshal cannot hold it): all in memory
    path.write_text(path.read_text().replace(
        'title = "run 10"', 'title = "run 10"\nparameters.when = {value = 2026-12-18, '
        'source = "log book"}'))
    dated = manifest.load(path)
    assert isinstance(dated.experiments, tuple) and dated == _whole(path)
    assert str(dated.experiments[-1].parameters["when"]["value"]) == "2026-12-18"
    monkeypatch.setattr(store, "IN_MEMORY", 512)
    assert isinstance(manifest.load(path).experiments, tuple)  # a small campaign: in memory


@pytest.mark.parametrize("collide", [False, True])
def test_a_large_campaigns_twice_named_experiments_are_each_named_at_their_line(
        tmp_path, monkeypatch, collide):
    """The check keeps 8 bytes per experiment (its id's hash) and reads the experiments again
    only where two hashes are equal: an id named three times (once by an experiment that fails
    its own checks) gives a problem at each later one's header line; ids whose hashes merely
    collide (every hash made equal) are not twins."""
    from pipeline.bench import campaign as synthetic
    from pipeline.manifest import check, store

    monkeypatch.setattr(store, "IN_MEMORY", 4)
    if collide:
        monkeypatch.setattr(check, "_id_hash", lambda exp_id: 7)
    path = synthetic.write(tmp_path / "campaign", 11, decay_samples=64)
    text = path.read_text()
    text = text.replace('id = "run-0006"', 'id = "run-0002"').replace(
        'id = "run-0009"', 'id = "run-0002"').replace(  # twice more; the last one fails
        'title = "run 9"\nmode = 1', 'title = "run 9"\nmode = "one"')
    path.write_text(text)
    with pytest.raises(InputError) as err:
        manifest.load(path)
    msg, lines = err.value.message, text.splitlines()
    assert msg.startswith("3 problems: "), msg
    found = [(int(part.removeprefix("line ").split(":")[0]), part.split(": ", 1)[1])
             for part in msg.split(": ", 1)[1].split("; line ")]
    headers = [n for n, line in enumerate(lines, 1) if line == "[[experiment]]"]
    assert found == [(headers[6], "experiment 'run-0002' appears twice"),
                     (headers[9], "experiment 'run-0002': mode = 'one' is not a int"),
                     (headers[9], "experiment 'run-0002' appears twice")], found


def test_every_problem_of_a_recording_is_reported_at_once(campaign):
    """A misspelt key, a bad band and a missing file in one recording: all three in one error
    (only the first was, so fixing them took three runs)."""
    bad = GOOD.replace('method = "real-part"', 'method = "real-part"\nmode = 2', 1)
    bad = bad.replace("band_hz = [4.85, 5.12]", "band_hz = [5.12, 4.85]", 1)
    bad = bad.replace('file = "5.1/mode1_uncontrolled.uff"', 'file = "5.1/missing.uff"', 1)
    with pytest.raises(InputError) as err:
        manifest.load(_write(campaign, bad))
    message = err.value.message
    assert message.startswith("3 problems: ")
    for part in ("unknown key 'mode' (did you mean 'modes'?)", "not an increasing pair",
                 "'5.1/missing.uff' named by the manifest does not exist"):
        assert part in message


def test_a_multichannel_recording_is_one_manifest_entry(tmp_path):
    """Issue 35: a manifest recording could name one channel only. `dataset = [1, 2, 3]` makes
    one recording per dataset of the file, each its own result (role numbered); a bad list is
    refused by name."""
    head = ('[campaign]\ntitle = "t"\n\n[[experiment]]\nid = "beam"\ntitle = "Beam"\n\n'
            '[[experiment.recording]]\ncondition = "impact"\nkind = "time"\nrole = "decay"\n'
            'file = "multi.csv"\nmethod = "log-decrement"\nband_hz = [5, 25]\n')
    (tmp_path / "multi.csv").write_text("time,a,b,c\n0,1,2,3\n0.01,1,2,3\n")
    (tmp_path / "experiments.toml").write_text(head + "dataset = [1, 3]\n")
    (exp,) = manifest.load(tmp_path / "experiments.toml").experiments
    assert [(r.key, r.dataset) for r in exp.recordings] == [("beam/impact.decay-1", 1),
                                                            ("beam/impact.decay-3", 3)]
    for bad in ("[]", "[1, 1]", "[0, 2]", '["a"]', "[true]"):
        (tmp_path / "experiments.toml").write_text(head + f"dataset = {bad}\n")
        with pytest.raises(InputError, match="is not a positive integer or a list of distinct"):
            manifest.load(tmp_path / "experiments.toml")


def test_an_frf_sets_modes_kept_and_dropped_by_hand_are_read_and_checked(campaign):
    """keep_hz, drop_hz and pick_tolerance on an frf-set recording are modal's --keep, --drop
    and --pick-tolerance (issue 37); the recording's modal analysis follows them; on another
    kind, or with values that name no frequency, they are refused with the rest."""
    from pipeline import stages

    entry = 'file = "6.3/roving_modes1-3.uff"\nmethod = "modal"\nband_hz = [0.5, 12.0]\n'
    text = GOOD.replace(entry, entry + "drop_hz = [1.38]\npick_tolerance = 0.02\n", 1)
    m = manifest.load(_write(campaign, text))
    (rec,) = [r for e in m.experiments for r in e.recordings if r.role == "modes1_3"]
    assert (rec.keep_hz, rec.drop_hz, rec.pick_tolerance) == ((), (1.38,), 0.02)
    out, _, _ = stages.modal([rec.path], band_hz=rec.band_hz, n_modes=rec.modes, recording=rec)
    assert [round(m["fn_hz"], 1) for m in out["modes"]] == [7.6, 9.1]
    assert out["chosen_by_hand"] == {"keep_hz": [], "drop_hz": [1.38], "tolerance": 0.02}
    bad = text.replace('method = "real-part"', 'method = "real-part"\nkeep_hz = [5.0]', 1)
    bad = bad.replace("drop_hz = [1.38]", 'drop_hz = [-1.0, "x"]', 1)
    bad = bad.replace("pick_tolerance = 0.02", "pick_tolerance = 0.7", 1)
    with pytest.raises(InputError) as err:
        manifest.load(_write(campaign, bad))
    for part in ("keep_hz is for an frf-set (modal) or ambient (oma) recording, not frf",
                 "drop_hz = [-1.0, 'x'] must be a list of positive frequencies, Hz",
                 "pick_tolerance = 0.7 must be a share of the frequency between 0 and 0.5"):
        assert part in err.value.message, err.value.message


def test_an_frf_sets_geometry_file_and_trace_lines_are_read_and_checked(campaign):
    """`geometry` (a node table or UFF file inside the campaign) and `trace_lines` (chains of
    nodes) on an frf-set recording are modal's --geometry and --trace-lines (issue 37): the
    result's geometry holds the table's extra node and the named line, the job reads the
    table (a changed table is a changed input), and bad values are refused with the rest."""
    from pipeline import stages
    from pipeline.campaign.jobs import Job
    from pipeline.io import geometry

    own = geometry.read(campaign / "6.3/roving_modes1-3.uff")
    (campaign / "6.3/nodes.csv").write_text("node,x [m],y [m],z [m]\n" + "".join(
        f"{n},{p[0]:.17g},{p[1]:.17g},{p[2]:.17g}\n" for n, p in zip(own.nodes, own.xyz)) + "99,0,0,0\n")
    entry = 'file = "6.3/roving_modes1-3.uff"\nmethod = "modal"\nband_hz = [0.5, 12.0]\n'
    text = GOOD.replace(entry, entry + 'geometry = "6.3/nodes.csv"\ntrace_lines = [[1, 99]]\n', 1)
    m = manifest.load(_write(campaign, text))
    (exp,) = [e for e in m.experiments if any(r.role == "modes1_3" for r in e.recordings)]
    (rec,) = [r for r in exp.recordings if r.role == "modes1_3"]
    assert rec.geometry_path == str(campaign / "6.3/nodes.csv") and rec.trace_lines == ((1, 99),)
    assert Job(rec, exp, "build", "m.toml").inputs()[:2] == [rec.path, rec.geometry_path]
    out, _, _ = stages.modal([rec.path], band_hz=rec.band_hz, n_modes=rec.modes, recording=rec)
    assert [1, 99] in out["geometry"]["lines"] and [1, 3] in out["geometry"]["lines"]
    assert 99 in [n["node"] for n in out["geometry"]["nodes"]]
    bad = text.replace('method = "real-part"', 'method = "real-part"\ntrace_lines = [[1, 2]]', 1)
    bad = bad.replace('geometry = "6.3/nodes.csv"', 'geometry = "6.3/none.csv"', 1)
    bad = bad.replace("trace_lines = [[1, 99]]", "trace_lines = [[1], [2, -3]]", 1)
    with pytest.raises(InputError) as err:
        manifest.load(_write(campaign, bad))
    for part in ("trace_lines is for an frf-set (modal) or ambient (oma) recording, not frf",
                 "trace_lines = [[1], [2, -3]] must be a list of chains of node numbers",
                 "'6.3/none.csv' named by the manifest does not exist"):
        assert part in err.value.message, err.value.message
