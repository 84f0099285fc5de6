# Illumination-corrected texture extraction from fitted images (end of section 3.1).
mm_add_library(mm_runtime_texture SOURCES texture_extraction.cc
  DEPS mm_runtime_fit mm_runtime_render mm_runtime_model mm_formats mm_opencv)
