# runtime/landmarks tests: runtime_landmarks_<file>, one gtest executable per *_test.cc. They read the real
# inputs (tools/fetch-real-inputs.sh) and skip when those are absent. dlib_fidelity_test compares with
# dlib's own classes and so links dlib itself.
file(GLOB sources CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/*_test.cc)
foreach(test_source ${sources})
  get_filename_component(test_name ${test_source} NAME_WE)
  mm_add_test(runtime_landmarks_${test_name} SOURCES ${test_source} DEPS mm_runtime LABELS runtime)
endforeach()
find_package(dlib 19 REQUIRED CONFIG)
target_link_libraries(runtime_landmarks_dlib_fidelity_test PRIVATE dlib::dlib)
