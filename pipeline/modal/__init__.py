"""Modal analysis of FRF sets: the FRFs of one test (a roving response or reference over many
points) analysed together, as every modal test is.

- :mod:`pipeline.modal.frfset`: the set, checked (one frequency grid, one form and unit), in the
  receptance-like form the models use, with each line's noise.
- :mod:`pipeline.modal.lscf`: the least-squares complex-frequency estimator over model orders
  (the stabilization diagram) and the automatic selection of the physical poles.
- :mod:`pipeline.modal.globalfit`: the maximum-likelihood fit of poles shared by every FRF, with
  residues and residual terms per FRF, and its intervals.
- :mod:`pipeline.modal.shapes`: MAC, modal phase collinearity, mean phase deviation.
- :mod:`pipeline.modal.analysis`: :func:`~pipeline.modal.analysis.modal_analysis`, the stage.
"""
