# Runtime tests, one folder per runtime stage (runtime/<stage>/), one gtest executable per *_test.cc, named
# runtime_<stage>_<file>.
# The fitter's known truth first (fit/truth/: library mm_fit_truth, for the fit tests and bench/).
add_subdirectory(fit/truth)
# The tracker's known truth (track/truth/: library mm_track_truth, for the track tests and bench/).
add_subdirectory(track/truth)
foreach(stage model render fit texture speech composite reanimate video track)
  file(GLOB sources CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/${stage}/*_test.cc)
  foreach(test_source ${sources})
    get_filename_component(test_name ${test_source} NAME_WE)
    mm_add_test(runtime_${stage}_${test_name} SOURCES ${test_source} DEPS mm_runtime LABELS runtime)
  endforeach()
endforeach()
# The truth's own tests; they build a small model once per build folder with the tools (fit/truth_test.cc).
target_link_libraries(runtime_fit_truth_test PRIVATE mm_fit_truth)
add_dependencies(runtime_fit_truth_test mm-synth mm-build)

# The track truth's own tests; they use the speech tests' model (reanimate_model.h, built with the tools).
target_link_libraries(runtime_track_truth_test PRIVATE mm_track_truth)
add_dependencies(runtime_track_truth_test mm-synth mm-build)
# Tracking whole synthetic clips against their truth (the same model).
target_link_libraries(runtime_track_video_tracker_test PRIVATE mm_track_truth)
add_dependencies(runtime_track_video_tracker_test mm-synth mm-build)

# runtime/landmarks (dlib): its own folder file, since one test also links dlib itself.
add_subdirectory(landmarks)
# The speech animation and video reanimation tests build a small model with the tools once per build folder (reanimate_model.h).
add_dependencies(runtime_reanimate_speech_animation_test mm-synth mm-build)
add_dependencies(runtime_reanimate_video_reanimator_test mm-synth mm-build)

# The Python module (runtime/python) with pytest, run by Debian's interpreter against the built module.
# The fit and speech tests use the speech tests' model (built with the tools, as reanimate_model.h does).
if(MM_BUILD_PYTHON)
  # The speech tests' model for Python: this program builds it (reanimate_model.h) and prints its path.
  add_executable(reanimate_test_model reanimate/reanimate_test_model_main.cc)
  target_link_libraries(reanimate_test_model PRIVATE mm_warnings)
  target_compile_definitions(reanimate_test_model PRIVATE MM_BINARY_DIR="${CMAKE_BINARY_DIR}")
  target_include_directories(reanimate_test_model PRIVATE ${MM_SOURCE_ROOT})
  add_test(NAME runtime_python_test
           COMMAND ${Python_EXECUTABLE} -m pytest -q -p no:cacheprovider ${CMAKE_CURRENT_SOURCE_DIR}/python)
  set_tests_properties(runtime_python_test PROPERTIES LABELS runtime ENVIRONMENT
    "PYTHONPATH=${CMAKE_BINARY_DIR}/python;MM_SOURCE_ROOT=${MM_SOURCE_ROOT};MM_BINARY_DIR=${CMAKE_BINARY_DIR};MM_BIN=${CMAKE_BINARY_DIR}/bin;MM_REANIMATE_TEST_MODEL_TOOL=$<TARGET_FILE:reanimate_test_model>;PYTHONDONTWRITEBYTECODE=1")
  add_custom_target(runtime_python_test_deps ALL DEPENDS reanimate reanimate_test_model mm-synth mm-build mm-fit mm-render)
endif()
