# Shared by every builder stage: meshes and mesh files, the cylindrical projection and a cylindrical
# renderer of meshes, scan previews, Procrustes alignment (section 2.4) and PCA (section 2.5).
mm_add_library(mm_builder_core
  SOURCES mesh.cc mesh_io.cc cylindrical_raycast.cc scan_preview.cc procrustes.cc pca.cc
  DEPS mm_formats mm_formats_exr mm_formats_image mm_opencv mm_spectra Threads::Threads)
