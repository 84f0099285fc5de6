# Fuzz harnesses (docs/FUZZING.md). The harness bodies (mm_fuzz_targets) are built in every build that
# needs them: the regression test runs them under gcc; with MM_FUZZ (clang), one libFuzzer executable per
# harness goes to <build>/fuzz/<name>_fuzzer. mm-fuzz-seeds writes the generated seed files of
# fuzz/corpus/ (formats without a sample in data-samples/).
mm_add_library(mm_fuzz_targets SOURCES fuzz_targets.cc DEPS mm_builder_core mm_runtime_model mm_formats_exr mm_hdf5)
set_target_properties(mm_fuzz_targets PROPERTIES EXCLUDE_FROM_ALL TRUE)

add_executable(mm-fuzz-seeds EXCLUDE_FROM_ALL make_seeds.cc)
target_link_libraries(mm-fuzz-seeds PRIVATE mm_builder_core mm_runtime_model mm_formats_exr mm_warnings)
target_include_directories(mm-fuzz-seeds PRIVATE ${MM_SOURCE_ROOT})

if(MM_FUZZ)
  set(MM_FUZZ_HARNESSES
      model:FuzzModelFile fit:FuzzFitFile track:FuzzTrackFile correspondence:FuzzCorrespondence
      scan_exr:FuzzScanExr obj:FuzzObj ply:FuzzPly landmarks:FuzzLandmarks phonemes:FuzzPhonemes
      coefficients:FuzzCoefficients wav:FuzzWav image:FuzzImage)
  add_custom_target(mm_fuzzers)
  foreach(entry ${MM_FUZZ_HARNESSES})
    string(REPLACE ":" ";" parts ${entry})
    list(GET parts 0 harness)
    list(GET parts 1 function)
    add_executable(${harness}_fuzzer fuzzer_main.cc)
    target_compile_definitions(${harness}_fuzzer PRIVATE MM_FUZZ_FUNCTION=${function})
    target_link_libraries(${harness}_fuzzer PRIVATE mm_fuzz_targets mm_warnings)
    target_link_options(${harness}_fuzzer PRIVATE -fsanitize=fuzzer)
    set_target_properties(${harness}_fuzzer PROPERTIES RUNTIME_OUTPUT_DIRECTORY ${CMAKE_BINARY_DIR}/fuzz)
    add_dependencies(mm_fuzzers ${harness}_fuzzer)
  endforeach()
endif()
