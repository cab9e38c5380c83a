"""Measuring the output: `evaluate` (measures of fused or single-sensor skeletons, with and
without ground truth), `stats` (real sensors' error statistics) and `reference` (a plain NumPy
implementation of the fusion, the tests' oracle)."""
