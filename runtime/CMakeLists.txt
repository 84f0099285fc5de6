# The lean runtime: Eigen, HDF5 (through mm_formats) and OpenCV only. No CGAL, OpenMesh, Spectra, OpenEXR.
file(GLOB MM_RUNTIME_SOURCES CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/*.cc)
if(MM_RUNTIME_SOURCES)
  mm_add_library(mm_runtime SOURCES ${MM_RUNTIME_SOURCES} DEPS mm_formats mm_opencv Threads::Threads)
endif()
