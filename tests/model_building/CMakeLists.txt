mm_add_test(model_building_math_test SOURCES math_test.cc DEPS mm_builder LABELS builder)
# Tests of the model-building stages (seed paper sections 2.4, 2.5), one file each.
foreach(stage teeth mouth analysis model_build)
  if(EXISTS ${CMAKE_CURRENT_SOURCE_DIR}/${stage}_test.cc)
    mm_add_test(model_building_${stage}_test SOURCES ${stage}_test.cc DEPS mm_builder LABELS builder)
  endif()
endforeach()
