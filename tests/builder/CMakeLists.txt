# One gtest executable per *_test.cc (builder: synthetic scanner, mesh ingest).
file(GLOB MM_BUILDER_TESTS CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/*_test.cc)
foreach(test_source ${MM_BUILDER_TESTS})
  get_filename_component(test_name ${test_source} NAME_WE)
  mm_add_test(builder_${test_name} SOURCES ${test_source} DEPS mm_builder LABELS builder)
endforeach()
