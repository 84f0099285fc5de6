# The tools' one option layer (tools/cli.h) and every executable's command line.
mm_add_test(tools_cli_test SOURCES cli_test.cc DEPS mm_cli LABELS tools)
add_dependencies(tools_cli_test mm-inspect mm-render mm-synth mm-build)
if(TARGET mm-analyze)
  add_dependencies(tools_cli_test mm-analyze)
endif()
