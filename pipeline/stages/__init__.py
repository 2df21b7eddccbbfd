"""The stages as functions: records in, the stage's JSON object out.

Each function here is what one ``pipeline <stage>`` command computes, without its file I/O: the
command line (:mod:`pipeline.cli`) reads the inputs, calls the function and writes or prints the
result; the campaign engine (:mod:`pipeline.campaign`) calls the same functions in its workers
on records it read there, so a campaign's outputs are byte for byte those of the per-stage
commands. Every function attributes an :class:`~pipeline.errors.InputError` of its estimator to
the file it reduced. The defaults of the estimators' options live here, once, for both callers.
"""

from pipeline.stages.common import (ASSUMPTION_KEYS, K31_COHERENCE_MIN, K31_PHASE_TOL_DEG,
                                    MODES_COHERENCE_MIN, N_BOOT, PROMINENCE_DB, SEED, as_ratio,
                                    assumed, json_text, noise_model, stamp, stated_form)
from pipeline.stages.estimates import (compare, damping, decay_json, estimate, frf_json, modes,
                                       voltage)
from pipeline.stages.sensors import coupling, drive_v_rms, k31, params_file
from pipeline.stages.structure import fe, modal, oma, shapes_csv, simulate

__all__ = ["ASSUMPTION_KEYS", "K31_COHERENCE_MIN", "K31_PHASE_TOL_DEG", "MODES_COHERENCE_MIN",
           "N_BOOT", "PROMINENCE_DB", "SEED", "as_ratio", "assumed", "compare", "coupling",
           "damping", "decay_json", "drive_v_rms", "estimate", "fe", "frf_json", "json_text",
           "k31", "modal", "modes", "noise_model", "oma", "params_file", "shapes_csv", "simulate",
           "stamp", "stated_form", "voltage"]
