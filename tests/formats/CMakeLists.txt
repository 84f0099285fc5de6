# One gtest executable per *_test.cc.
file(GLOB MM_FORMATS_TESTS CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/*_test.cc)
foreach(test_source ${MM_FORMATS_TESTS})
  get_filename_component(test_name ${test_source} NAME_WE)
  if(test_name STREQUAL "inspect_test")
    # The command-line checks run the real executable.
    mm_add_test(formats_${test_name} SOURCES ${test_source} DEPS mm_inspect LABELS formats)
    add_dependencies(formats_${test_name} mm-inspect)
  elseif(test_name STREQUAL "image_io_test")
    mm_add_test(formats_${test_name} SOURCES ${test_source} DEPS mm_formats_image LABELS formats)
  else()
    mm_add_test(formats_${test_name} SOURCES ${test_source} DEPS mm_formats_exr LABELS formats)
  endif()
endforeach()
