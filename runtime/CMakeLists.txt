# The lean runtime (seed paper section 3 onwards): Eigen, HDF5 (through mm_formats), OpenCV, dlib for
# the automatic feature points (landmarks/ only), libespeak-ng and pocketsphinx (speech/ only); no CGAL,
# OpenMesh, Spectra or OpenEXR. One library per stage of its data flow:
#   model (load, eq. 5 instances, instance files) -> render (camera, shading, rasterizer, derivatives) ->
#   landmarks (automatic feature points) -> fit (analysis by synthesis) -> texture (extraction) ->
#   speech (text to speech, forced alignment, visemes) -> composite, track, video as they land.
add_subdirectory(model)
add_subdirectory(render)
add_subdirectory(landmarks)
add_subdirectory(fit)
add_subdirectory(texture)
add_subdirectory(speech)

# Everything the runtime offers, for tools and downstream users.
add_library(mm_runtime INTERFACE)
target_link_libraries(mm_runtime INTERFACE mm_runtime_texture mm_runtime_fit mm_runtime_landmarks mm_runtime_render
  mm_runtime_model mm_runtime_speech)
