# mm_fit_truth: test faces with known truth and the error measures of the fitter's tests and benchmark
# (issue 14, "Accuracy with known truth"). Test code: it links the synthetic generator (mm_synth) and the
# builder's Procrustes, which no production target may.
mm_add_library(mm_fit_truth
  SOURCES truth_model.cc truth_scene.cc truth_metrics.cc
  DEPS mm_runtime mm_synth mm_builder_core mm_opencv)
