# Benchmarks (Google Benchmark). mm_render_bench compares our renderer with Mesa's software OpenGL
# (OSMesa, Debian package libosmesa6-dev) when that is installed; otherwise that part prints that it was
# skipped.
add_executable(mm_render_bench render_bench.cc)
target_link_libraries(mm_render_bench PRIVATE mm_runtime benchmark::benchmark mm_warnings)
set_target_properties(mm_render_bench PROPERTIES RUNTIME_OUTPUT_DIRECTORY ${CMAKE_BINARY_DIR}/bin)

find_library(MM_OSMESA_LIBRARY OSMesa)
find_path(MM_OSMESA_INCLUDE_DIR GL/osmesa.h)
if(MM_OSMESA_LIBRARY AND MM_OSMESA_INCLUDE_DIR)
  message(STATUS "mm_render_bench: comparing with OSMesa (${MM_OSMESA_LIBRARY})")
  target_compile_definitions(mm_render_bench PRIVATE MM_HAVE_OSMESA=1)
  target_include_directories(mm_render_bench SYSTEM PRIVATE ${MM_OSMESA_INCLUDE_DIR})
  target_link_libraries(mm_render_bench PRIVATE ${MM_OSMESA_LIBRARY})
else()
  message(STATUS "mm_render_bench: OSMesa not found (install libosmesa6-dev); the comparison will be skipped")
endif()

# The documentation images' model (from the ICT-FaceKit test data; not part of any shipped target).
add_executable(mm_make_doc_model make_doc_model.cc)
target_link_libraries(mm_make_doc_model PRIVATE mm_formats mm_cli mm_warnings)
target_compile_definitions(mm_make_doc_model PRIVATE MM_SOURCE_ROOT="${MM_SOURCE_ROOT}")
set_target_properties(mm_make_doc_model PROPERTIES RUNTIME_OUTPUT_DIRECTORY ${CMAKE_BINARY_DIR}/bin)

# Correspondence speed: one 512 x 512 scan matched on one core, per stage, and the peak memory.
add_executable(mm_correspondence_bench correspondence_bench.cc)
target_link_libraries(mm_correspondence_bench PRIVATE mm_correspondence mm_flow_baselines mm_synth benchmark::benchmark mm_warnings)
set_target_properties(mm_correspondence_bench PROPERTIES RUNTIME_OUTPUT_DIRECTORY ${CMAKE_BINARY_DIR}/bin)

# Fitting: speed per stage and memory, Levenberg-Marquardt against the paper's SGD, the real inputs'
# hold-out check (issue 14; docs/FITTING.md).
add_executable(mm_fit_bench fit_bench.cc)
target_link_libraries(mm_fit_bench PRIVATE mm_runtime mm_warnings)
target_compile_definitions(mm_fit_bench PRIVATE MM_SOURCE_ROOT="${MM_SOURCE_ROOT}")
target_include_directories(mm_fit_bench PRIVATE ${MM_SOURCE_ROOT})
set_target_properties(mm_fit_bench PROPERTIES RUNTIME_OUTPUT_DIRECTORY ${CMAKE_BINARY_DIR}/bin)

# Fitting accuracy against known truth (needs the tests' truth library, built with the tests).
if(TARGET mm_fit_truth)
  add_executable(mm_fit_truth_bench fit_truth_bench.cc)
  target_link_libraries(mm_fit_truth_bench PRIVATE mm_fit_truth mm_runtime mm_warnings)
  target_compile_definitions(mm_fit_truth_bench PRIVATE MM_SOURCE_ROOT="${MM_SOURCE_ROOT}")
  target_include_directories(mm_fit_truth_bench PRIVATE ${MM_SOURCE_ROOT})
  set_target_properties(mm_fit_truth_bench PROPERTIES RUNTIME_OUTPUT_DIRECTORY ${CMAKE_BINARY_DIR}/bin)
endif()

# Compositing: background continuation (section 3.3) once per still, coverage and blend per frame
# (docs/COMPOSITING.md).
add_executable(mm_composite_bench composite_bench.cc)
target_link_libraries(mm_composite_bench PRIVATE mm_runtime_composite benchmark::benchmark mm_warnings)
set_target_properties(mm_composite_bench PROPERTIES RUNTIME_OUTPUT_DIRECTORY ${CMAKE_BINARY_DIR}/bin)
# Movie encoding and decoding speed (runtime/video, docs/VIDEO.md): output frames per second through
# MovieWriter per x264 preset, run on one core with taskset -c 0.
add_executable(mm_video_bench video_bench.cc)
target_link_libraries(mm_video_bench PRIVATE mm_runtime_video benchmark::benchmark mm_warnings)
set_target_properties(mm_video_bench PROPERTIES RUNTIME_OUTPUT_DIRECTORY ${CMAKE_BINARY_DIR}/bin)

# Speech reanimation of a still: output frames per second at 640 x 480 with 4 sub-frames, per stage
# (speech, keyframes, rendering, compositing, encoding), on one core with taskset -c 0.
add_executable(mm_reanimate_bench reanimate_bench.cc)
target_link_libraries(mm_reanimate_bench PRIVATE mm_runtime benchmark::benchmark mm_warnings)
set_target_properties(mm_reanimate_bench PROPERTIES RUNTIME_OUTPUT_DIRECTORY ${CMAKE_BINARY_DIR}/bin)

# Tracking a video (issue 16): speed per stage, rate, memory and errors on a synthetic clip with known
# truth (needs the tests' truth library).
if(TARGET mm_track_truth)
  add_executable(mm_track_bench track_bench.cc)
  target_link_libraries(mm_track_bench PRIVATE mm_track_truth mm_runtime mm_warnings)
  target_include_directories(mm_track_bench PRIVATE ${MM_SOURCE_ROOT})
  set_target_properties(mm_track_bench PROPERTIES RUNTIME_OUTPUT_DIRECTORY ${CMAKE_BINARY_DIR}/bin)
endif()

# Video reanimation (issue 16): output frames per second at 640 x 480 on one core, per stage (decoding,
# tracked and new faces, compositing, revealed background, encoding), and one StillReanimator per frame for
# comparison; run with taskset -c 0.
add_executable(mm_video_reanimate_bench video_reanimate_bench.cc)
target_link_libraries(mm_video_reanimate_bench PRIVATE mm_runtime mm_warnings)
set_target_properties(mm_video_reanimate_bench PROPERTIES RUNTIME_OUTPUT_DIRECTORY ${CMAKE_BINARY_DIR}/bin)
