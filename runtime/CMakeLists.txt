# The lean runtime (seed paper section 3 onwards): Eigen, HDF5 (through mm_formats) and OpenCV only; no
# CGAL, OpenMesh, Spectra or OpenEXR. One library per stage of its data flow:
#   model (load, eq. 5 instances, instance files) -> render (camera, shading, rasterizer, derivatives) ->
#   fit, texture, composite, speech, track, video as they land.
add_subdirectory(model)
add_subdirectory(render)
add_subdirectory(landmarks)

# Everything the runtime offers, for tools and downstream users.
add_library(mm_runtime INTERFACE)
target_link_libraries(mm_runtime INTERFACE mm_runtime_landmarks mm_runtime_render mm_runtime_model)
