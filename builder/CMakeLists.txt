# The builder: offline model construction. May use OpenMesh, CGAL, Spectra and OpenEXR.
file(GLOB MM_BUILDER_SOURCES CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/*.cc)
if(MM_BUILDER_SOURCES)
  mm_add_library(mm_builder SOURCES ${MM_BUILDER_SOURCES}
    DEPS mm_formats mm_formats_exr mm_opencv mm_spectra CGAL::CGAL OpenMeshCore Threads::Threads)
endif()
