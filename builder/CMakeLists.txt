# The builder: offline model construction. May use OpenMesh, CGAL, Spectra and OpenEXR.
file(GLOB MM_BUILDER_SOURCES CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/*.cc)
if(MM_BUILDER_SOURCES)
  mm_add_library(mm_builder SOURCES ${MM_BUILDER_SOURCES}
    DEPS mm_formats mm_formats_exr mm_opencv mm_spectra CGAL::CGAL OpenMeshCore TBB::tbb Threads::Threads)
endif()

# The model builder caches every match under a key that includes the code that computes matches: a
# SHA-256 over these sources (configure re-runs when one changes), so a changed matcher never reuses old
# matches and an unrelated rebuild does.
set(MM_MATCH_SOURCES optical_flow.cc optical_flow.h correspondence.cc correspondence.h correspond_stage.cc
    correspond_stage.h reference_mesh.cc reference_mesh.h pca.cc pca.h procrustes.cc procrustes.h)
set(_mm_match_hashes "")
foreach(f ${MM_MATCH_SOURCES})
  file(SHA256 ${CMAKE_CURRENT_SOURCE_DIR}/${f} _h)
  string(APPEND _mm_match_hashes "${_h}")
  set_property(DIRECTORY APPEND PROPERTY CMAKE_CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/${f})
endforeach()
string(SHA256 MM_CORRESPONDENCE_CODE_HASH "${_mm_match_hashes}")
set_source_files_properties(model_build.cc PROPERTIES
  COMPILE_DEFINITIONS "MM_CORRESPONDENCE_CODE_HASH=\"${MM_CORRESPONDENCE_CODE_HASH}\"")
