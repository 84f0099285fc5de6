# What a built model is worth (section 2.5): subspace angles between expressions and identities,
# compactness and generalisation, and the line plots that show them.
mm_add_library(mm_analysis SOURCES analysis.cc subspace.cc plot.cc DEPS mm_builder_core mm_formats mm_opencv)
