# Thin executables: parse and check options, call the library, print a summary, return an exit code.
# mm_cli: their one option layer (CLI11 option tables, one-line errors, exit codes; cli.h).
mm_add_library(mm_cli SOURCES cli.cc DEPS CLI11::CLI11 mm_formats)
mm_add_tool(mm-inspect SOURCES mm-inspect.cc DEPS mm_inspect mm_cli)
mm_add_tool(mm-render SOURCES mm-render.cc DEPS mm_runtime mm_cli)
mm_add_tool(mm-export SOURCES mm-export.cc DEPS mm_runtime_model mm_cli)
mm_add_tool(mm-fit SOURCES mm-fit.cc DEPS mm_runtime mm_cli)
mm_add_tool(mm-reanimate SOURCES mm-reanimate.cc DEPS mm_runtime mm_cli)
mm_add_tool(mm-synth SOURCES mm-synth.cc DEPS mm_synth mm_cli)
mm_add_tool(mm-build SOURCES mm-build.cc DEPS mm_builder mm_cli)
mm_add_tool(mm-analyze SOURCES mm-analyze.cc DEPS mm_analysis mm_cli)
mm_add_tool(mm-speech SOURCES mm-speech.cc DEPS mm_runtime_speech mm_cli)
mm_add_tool(mm-track SOURCES mm-track.cc DEPS mm_runtime mm_cli)
