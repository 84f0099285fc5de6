# The tests mirror the source folders: tests/formats, tests/builder/<stage>, tests/runtime/<stage>,
# tests/tools.
add_subdirectory(formats)
add_subdirectory(builder)
add_subdirectory(runtime)
add_subdirectory(tools)
