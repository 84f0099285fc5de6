# One gtest executable per *_test.cc. model_load_test needs the model file reader (formats/model_file.cc);
# it is built once the reader defines ReadModelFile.
file(GLOB MM_RUNTIME_TESTS CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/*_test.cc)
file(READ ${MM_SOURCE_ROOT}/formats/model_file.cc mm_model_file_source)
set_property(DIRECTORY APPEND PROPERTY CMAKE_CONFIGURE_DEPENDS ${MM_SOURCE_ROOT}/formats/model_file.cc)
foreach(test_source ${MM_RUNTIME_TESTS})
  get_filename_component(test_name ${test_source} NAME_WE)
  if(test_name STREQUAL "model_load_test" AND NOT mm_model_file_source MATCHES "ModelFile ReadModelFile\\(")
    message(STATUS "runtime_model_load_test skipped: formats/model_file.cc does not define ReadModelFile yet")
    continue()
  endif()
  mm_add_test(runtime_${test_name} SOURCES ${test_source} DEPS mm_runtime LABELS runtime)
endforeach()
