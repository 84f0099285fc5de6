# The tests mirror the source folders: tests/formats, tests/builder/<stage>, tests/runtime/<stage>,
# tests/tools; tests/fuzz runs the fuzzers' seeds and findings.
add_subdirectory(formats)
if(MM_BUILD_BUILDER_TESTS)
  add_subdirectory(builder)
endif()
add_subdirectory(runtime)
add_subdirectory(tools)
add_subdirectory(fuzz)
