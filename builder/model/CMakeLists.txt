# Building the model from corresponded scans (sections 2.4, 2.5): the mouth and its landmarks, the teeth,
# alignment, the inner mouth, joining identities with mouth shapes, PCA, the model file.
mm_add_library(mm_model_build
  SOURCES mouth.cc teeth.cc ibug68.cc lip_seam.cc model_build.cc
  DEPS mm_correspondence mm_ingest mm_builder_core)

# The model builder caches every match under a key that includes the code that computes matches: a
# SHA-256 over these sources (configure re-runs when one changes), so a changed matcher never reuses old
# matches and an unrelated rebuild does.
set(MM_MATCH_SOURCES
  correspondence/optical_flow.cc correspondence/optical_flow.h correspondence/correspondence.cc
  correspondence/correspondence.h correspondence/correspond_stage.cc correspondence/correspond_stage.h
  correspondence/reference_mesh.cc correspondence/reference_mesh.h core/pca.cc core/pca.h core/procrustes.cc
  core/procrustes.h core/cylinder.h core/cylindrical_raycast.cc core/cylindrical_raycast.h)
set(_mm_match_hashes "")
foreach(f ${MM_MATCH_SOURCES})
  file(SHA256 ${MM_SOURCE_ROOT}/builder/${f} _h)
  string(APPEND _mm_match_hashes "${_h}")
  set_property(DIRECTORY APPEND PROPERTY CMAKE_CONFIGURE_DEPENDS ${MM_SOURCE_ROOT}/builder/${f})
endforeach()
string(SHA256 MM_CORRESPONDENCE_CODE_HASH "${_mm_match_hashes}")
set_source_files_properties(model_build.cc PROPERTIES
  COMPILE_DEFINITIONS "MM_CORRESPONDENCE_CODE_HASH=\"${MM_CORRESPONDENCE_CODE_HASH}\"")
