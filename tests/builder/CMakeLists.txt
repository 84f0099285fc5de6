# Builder tests, one folder per builder stage (builder/<stage>/), one gtest executable per *_test.cc, named
# builder_<stage>_<file>. Tests may link the synthetic generator (mm_synth): it knows every answer.
# mm_add_stage_tests(STAGE DEPS ...)
function(mm_add_stage_tests stage)
  cmake_parse_arguments(ARG "" "" "DEPS" ${ARGN})
  file(GLOB sources CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/${stage}/*_test.cc)
  foreach(test_source ${sources})
    get_filename_component(test_name ${test_source} NAME_WE)
    mm_add_test(builder_${stage}_${test_name} SOURCES ${test_source} DEPS ${ARG_DEPS} LABELS builder)
  endforeach()
endfunction()

mm_add_stage_tests(core DEPS mm_builder_core mm_analysis)
mm_add_stage_tests(synth DEPS mm_synth)
mm_add_stage_tests(ingest DEPS mm_ingest mm_synth)
mm_add_stage_tests(correspondence DEPS mm_correspondence mm_flow_baselines mm_ingest mm_synth)
mm_add_stage_tests(model DEPS mm_model_build mm_synth)
mm_add_stage_tests(analysis DEPS mm_analysis mm_builder_core)

# Tests that run the executables.
add_dependencies(builder_correspondence_correspond_tool_test mm-build mm-synth)
add_dependencies(builder_model_model_build_test mm-build mm-synth mm-inspect)
