# Tests that run the executables in tools/ as a user would.
mm_add_test(tools_mm_render_test SOURCES mm_render_test.cc DEPS mm_runtime LABELS tools)
add_dependencies(tools_mm_render_test mm-render)
