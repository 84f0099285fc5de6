# Compositing: background continuation in still images (section 3.3, eq. 9) and the anti-aliased face over
# the background (section 4, step 5).
mm_add_library(mm_runtime_composite SOURCES background_continuation.cc composite.cc DEPS mm_opencv)
