# Illumination-corrected texture extraction from fitted images (end of section 3.1), and the fit file of a
# fitted image (fit_record.h).
mm_add_library(mm_runtime_texture SOURCES texture_extraction.cc fit_record.cc
  DEPS mm_runtime_fit mm_runtime_render mm_runtime_model mm_formats mm_opencv)
