# Tests that run the executables in tools/ as a user would.
mm_add_test(tools_mm_render_test SOURCES mm_render_test.cc DEPS mm_runtime LABELS tools)
add_dependencies(tools_mm_render_test mm-render mm-export)

# The tools' one option layer (tools/cli.h) and every executable's command line.
mm_add_test(tools_cli_test SOURCES cli_test.cc DEPS mm_cli LABELS tools)
add_dependencies(tools_cli_test mm-inspect mm-render mm-export mm-synth mm-build mm-analyze mm-fit mm-speech mm-reanimate mm-track)

# mm-fit on a rendered face with known pose, and its bad inputs.
mm_add_test(tools_mm_fit_test SOURCES mm_fit_test.cc DEPS mm_runtime LABELS tools)
add_dependencies(tools_mm_fit_test mm-fit mm-render)

# mm-speech: text to speech, alignment of its own audio, visemes, and its bad inputs.
mm_add_test(tools_mm_speech_test SOURCES mm_speech_test.cc DEPS mm_formats LABELS tools)
add_dependencies(tools_mm_speech_test mm-speech)

# mm-reanimate: a still, a sentence (MP4 with sound in sync, lips closing on bilabials), bad inputs.
mm_add_test(tools_mm_reanimate_test SOURCES mm_reanimate_test.cc DEPS mm_runtime LABELS tools)
add_dependencies(tools_mm_reanimate_test mm-reanimate mm-fit mm-synth mm-build)

# mm-track: the real talking-head clip tracked through all frames against dlib's points, bad inputs.
mm_add_test(tools_mm_track_test SOURCES mm_track_test.cc DEPS mm_runtime LABELS tools)
add_dependencies(tools_mm_track_test mm-track mm-synth mm-build)

# mm-export: the model as glTF with its morph targets, the same mesh as mm-render --mesh FILE.glb, bad inputs.
mm_add_test(tools_mm_export_test SOURCES mm_export_test.cc DEPS mm_runtime_model LABELS tools)
add_dependencies(tools_mm_export_test mm-export mm-render)
