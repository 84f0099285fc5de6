# The lean runtime (seed paper section 3 onwards): Eigen, HDF5 (through mm_formats), OpenCV, dlib for
# the automatic feature points (landmarks/ only), libespeak-ng and pocketsphinx (speech/ only); no CGAL,
# OpenMesh, Spectra or OpenEXR. One library per stage of its data flow:
#   model (load, eq. 5 instances, instance files) -> render (camera, shading, rasterizer, derivatives) ->
#   landmarks (automatic feature points) -> fit (analysis by synthesis) -> texture (extraction) ->
#   speech (text to speech, forced alignment, visemes) -> composite (background continuation,
#   compositing) -> reanimate (mouth trajectories, stills) -> video (movies with sound through ffmpeg,
#   reading, probing) -> track (a face through a video).
add_subdirectory(model)
add_subdirectory(render)
add_subdirectory(landmarks)
add_subdirectory(fit)
add_subdirectory(texture)
add_subdirectory(speech)
add_subdirectory(composite)
add_subdirectory(video)
add_subdirectory(reanimate)
add_subdirectory(track)

# Everything the runtime offers, for tools and downstream users.
add_library(mm_runtime INTERFACE)
target_link_libraries(mm_runtime INTERFACE mm_runtime_track mm_runtime_reanimate mm_runtime_video mm_runtime_composite mm_runtime_speech
  mm_runtime_texture mm_runtime_fit mm_runtime_landmarks mm_runtime_render mm_runtime_model)

# The Python module reanimate (pybind11) over all of it.
if(MM_BUILD_PYTHON)
  add_subdirectory(python)
endif()
