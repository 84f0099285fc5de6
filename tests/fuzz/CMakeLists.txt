# Every seed of fuzz/corpus/ and every past finding of fuzz/regressions/ through the harness bodies of
# fuzz/fuzz_targets.h, in the normal (and the sanitizer) build.
mm_add_test(fuzz_regression_test SOURCES fuzz_regression_test.cc DEPS mm_fuzz_targets LABELS fuzz)
