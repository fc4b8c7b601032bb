"""The experiments layer: the Table III sweep, calibration, relevance, inspection,
plots and benchmarks. Imports every layer below it."""
