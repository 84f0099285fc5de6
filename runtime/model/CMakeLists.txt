#The Morphable Model in memory(eq.5), loaded from our model files and Basel Face Model files; instance
#meshes, coefficient files and images; glTF 2.0 export with morph targets.
mm_add_library(mm_runtime_model SOURCES morphable_model.cc model_load.cc instance_io.cc gltf_export.cc DEPS mm_formats mm_formats_image mm_opencv)
