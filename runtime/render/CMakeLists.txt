# The imaging model of section 3.1: camera, illumination and colour transform, our z-buffer rasterizer and
# the analytic derivatives of a rendered pixel for fitting.
mm_add_library(mm_runtime_render SOURCES rasterizer.cc render_derivatives.cc
  DEPS mm_runtime_model mm_formats mm_opencv Threads::Threads)
