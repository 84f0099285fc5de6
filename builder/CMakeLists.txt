# The builder: offline model construction (seed paper section 2), one library per stage of the data flow
#   scans (EXR, or meshes -> ingest) -> correspond (optical flow, bootstrapping) -> model (align, teeth,
#   join identities with mouth shapes, PCA) -> model.h5;  analysis reads the model.
# core is shared by all stages; synth (the synthetic test data) is linked only by mm-synth, the tests and
# the benchmarks, never by the real pipeline. The builder may use CGAL (ingest), Spectra (core PCA), OpenEXR
# (through mm_formats_exr) and OpenCV; the runtime uses none of the first three.
add_subdirectory(core)
add_subdirectory(synth)
add_subdirectory(ingest)
add_subdirectory(correspondence)
add_subdirectory(model)
add_subdirectory(analysis)

# What mm-build links: the whole real pipeline.
add_library(mm_builder INTERFACE)
target_link_libraries(mm_builder INTERFACE mm_model_build mm_ingest mm_correspondence mm_builder_core)
