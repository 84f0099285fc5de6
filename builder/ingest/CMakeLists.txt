# Mesh ingest: a real scan mesh resampled into a cylindrical scan by ray casting (CGAL AABB tree).
mm_add_library(mm_ingest SOURCES ingest.cc DEPS mm_builder_core CGAL::CGAL)
