# Analysis-by-synthesis fitting (section 3.1): the image pyramid, the cost terms E_I, E_F, E_P and their
# derivatives, contour feature points, the staged Gauss-Newton / stochastic gradient minimisation.
mm_add_library(mm_runtime_fit SOURCES fit_options.cc fit_image.cc fit_state.cc fit_terms.cc contour.cc fitter.cc
  fit_pictures.cc
  DEPS mm_runtime_render mm_runtime_model mm_formats mm_opencv)
