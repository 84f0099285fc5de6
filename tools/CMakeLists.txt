# Thin executables: parse and check options, call the library, print a summary, return an exit code.
mm_add_tool(mm-inspect SOURCES mm-inspect.cc DEPS mm_inspect)
mm_add_tool(mm-render SOURCES mm-render.cc DEPS mm_runtime)
mm_add_tool(mm-synth SOURCES mm-synth.cc DEPS mm_synth)
mm_add_tool(mm-build SOURCES mm-build.cc DEPS mm_builder)
mm_add_tool(mm-analyze SOURCES mm-analyze.cc DEPS mm_analysis)
