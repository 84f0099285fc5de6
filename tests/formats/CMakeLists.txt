mm_add_test(formats_core_test SOURCES core_test.cc DEPS mm_formats LABELS formats)
