mm_add_test(model_building_math_test SOURCES math_test.cc DEPS mm_builder LABELS builder)
