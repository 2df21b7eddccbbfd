"""Make rules derived from a campaign manifest (``pipeline manifest MANIFEST OUT.mk``).

The Makefile includes the generated file. It holds one ingest rule per recording (and the stage
that reduces it, as a target-specific STAGE) and one rule per table; reducing an ingested
recording is a pattern rule of the Makefile itself. Paths are
written with the Makefile's ``$(RAW)``, ``$(BUILD)`` and ``$(REPORTS)`` so that the rules
follow ``make RAW=...``.
"""

from __future__ import annotations

from pathlib import Path

from pipeline.manifest import Manifest

#: Reduction method -> the stage command that applies it.
STAGES = {"real-part": "damping", "fit": "damping", "log-decrement": "damping",
          "peak-to-peak": "voltage", "k31": "k31", "modes": "modes"}

#: Table name -> output base below $(REPORTS)/tables.
TABLE_FILES = {"4-1": "table_4_1", "4-2": "table_4_2", "4-3": "table_4_3", "4-4": "table_4_4",
               "4-5": "table_4_5", "5-1": "table_5_1", "5-2": "table_5_2", "5-3": "table_5_3", "6-1": "table_6_1",
               "6-2": "table_6_2", "methods": "damping_methods"}
#: Methods whose recordings the damping-methods comparison reduces again by every method.
COMPARED = ("fit", "real-part", "log-decrement")
#: Kinds read as they are by the tables stage (no build step).
REFERENCE_KINDS = ("listing", "parameters")


def _escape(path: str) -> str:
    return path.replace(" ", "\\ ")


def _partner(m: Manifest, exp, rec):
    """The accelerometer recording a coupling recording is reduced with."""
    from pipeline.errors import InputError

    for r in exp.recordings:
        if r.condition == rec.condition and r.role == "accelerometer" and r.kind == "frf":
            return r
    raise InputError(f"recording {rec.key!r} (method coupling) needs an FRF recording with "
                     f"role 'accelerometer' under the condition {rec.condition!r}", m.path)


def rules(m: Manifest, manifest_path: str | Path) -> str:
    """The text of the make include file for manifest `m`."""
    out = [f"# Generated from {manifest_path} by `pipeline manifest`; do not edit.\n"]
    results = []
    for exp in m.experiments:
        for rec in exp.recordings:
            raw = f"$(RAW)/{_escape(rec.file)}"
            if rec.method == "coupling":
                acc = _partner(m, exp, rec)
                params = [f"$(RAW)/{_escape(r.file)}" for r in exp.recordings
                          if r.kind == "parameters"]
                dataset = f" --dataset {rec.dataset}" if rec.dataset else ""
                out.append(f"$(BUILD)/{rec.key}.csv: {raw} $(STAGE_SRC) $(BOOTSTRAP)\n"
                           f"\t$(PIPELINE) ingest $< $@ --kind frf{dataset}\n"
                           f"$(BUILD)/{rec.key}.json: $(BUILD)/{rec.key}.csv $(BUILD)/{acc.key}.csv "
                           f"{' '.join(params)} $(MANIFEST) $(STAGE_SRC)\n"
                           f"\t$(PIPELINE) coupling $(BUILD)/{rec.key}.csv $(BUILD)/{acc.key}.csv "
                           f"--manifest $(MANIFEST) --recording {rec.key} -o $@\n")
            elif rec.kind in ("frf", "time"):
                dataset = f" --dataset {rec.dataset}" if rec.dataset else ""
                out.append(f"$(BUILD)/{rec.key}.csv: {raw} $(STAGE_SRC) $(BOOTSTRAP)\n"
                           f"\t$(PIPELINE) ingest $< $@ --kind {rec.kind}{dataset}\n"
                           f"$(BUILD)/{rec.key}.json: STAGE := {STAGES[rec.method]}\n")
            elif rec.kind == "deck" and rec.method == "simulate":
                measured = [f"$(BUILD)/{r.key}.json" for r in m.table_inputs("5-3")
                            if r.method in ("fit", "log-decrement")]
                out.append(f"$(BUILD)/{rec.key}.json: {raw} $(MANIFEST) $(STAGE_SRC) "
                           f"{' '.join(measured)}\n\t$(PIPELINE) simulate $(MANIFEST) "
                           f"{rec.key} {' '.join(measured)} $@\n")
            elif rec.kind == "deck":
                json, shapes = f"$(BUILD)/{rec.key}.json", f"$(BUILD)/{rec.key}.shapes.csv"
                out.append(f"{json} {shapes} &: {raw} $(MANIFEST) $(STAGE_SRC) $(BOOTSTRAP)\n"
                           f"\t$(PIPELINE) fe $< --manifest $(MANIFEST) --recording {rec.key} "
                           f"-o {json} --shapes {shapes}\n")
            if rec.kind not in REFERENCE_KINDS:
                results.append(f"$(BUILD)/{rec.key}.json")
            if "methods" in exp.tables and rec.method in COMPARED:
                out.append(f"$(BUILD)/{rec.key}.methods.json: $(BUILD)/{rec.key}.csv $(MANIFEST) "
                           f"$(STAGE_SRC)\n\t$(PIPELINE) compare $< --manifest $(MANIFEST) "
                           f"--recording {rec.key} -o $@\n")
    out.append(f"RESULTS := {' '.join(results)}\n")
    tables = []
    for table, base in TABLE_FILES.items():
        if table == "methods":
            inputs = [f"$(BUILD)/{r.key}.methods.json" for r in m.table_inputs(table)
                      if r.method in COMPARED]
        else:
            inputs = [f"$(RAW)/{_escape(r.file)}" if r.kind in REFERENCE_KINDS else
                      f"$(BUILD)/{r.key}.json" for r in m.table_inputs(table)]
        if not inputs:
            continue
        stem = f"$(REPORTS)/tables/{base}"
        targets = f"{stem}.csv {stem}.md {stem}.tex"
        tables.extend(targets.split())
        out.append(f"{targets} &: $(MANIFEST) $(STAGE_SRC) {' '.join(inputs)}\n"
                   f"\t$(PIPELINE) tables {table} $(MANIFEST) $(filter %.json,$^) {stem}\n")
    out.append(f"TABLES := {' '.join(tables)}\n")
    ingested = [f"$(BUILD)/{r.key}.csv" for e in m.experiments for r in e.recordings
                if r.kind in ("frf", "time")]
    shapes = [f"$(BUILD)/{r.key}.shapes.csv" for e in m.experiments for r in e.recordings
              if r.kind == "deck" and r.method == "fe"]
    out.append(f"REPORT := $(REPORTS)/report.md $(REPORTS)/report.html\n"
               f"$(REPORT) &: $(TABLES) {' '.join(results + ingested + shapes)} $(STAGE_SRC)\n"
               f"\t$(PIPELINE) report $(MANIFEST) $(BUILD) $(REPORTS)\n")
    return "\n".join(out)
