"""The virtual laboratory: re-creates the thesis's lost analyzer recordings.

The lab knows the true modal parameters (scenario files in ``pipeline/lab/scenarios/``) and
writes only what a real analyzer would (channels, units, settings, date) into ``raw/``. No
reduction stage imports this package or reads its scenarios; ``tests/test_lab_boundary.py``
enforces it.
"""
