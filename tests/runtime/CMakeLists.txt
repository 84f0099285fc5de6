# Runtime tests, one folder per runtime stage (runtime/<stage>/), one gtest executable per *_test.cc, named
# runtime_<stage>_<file>.
foreach(stage model render fit)
  file(GLOB sources CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/${stage}/*_test.cc)
  foreach(test_source ${sources})
    get_filename_component(test_name ${test_source} NAME_WE)
    mm_add_test(runtime_${stage}_${test_name} SOURCES ${test_source} DEPS mm_runtime LABELS runtime)
  endforeach()
endforeach()

# runtime/landmarks (dlib): its own folder file, since one test also links dlib itself.
add_subdirectory(landmarks)
