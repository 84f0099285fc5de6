// glTF 2.0 binary files (.glb) of an instance of eq. (5) with the model's components as morph targets, for
// 3D tools (Blender, three.js and every other glTF client). Written by our own encoder (nlohmann-json for the
// JSON chunk) and checked against the specification by the Khronos validator (tests/runtime/model/
// gltf_export_test.cc, tools/check-clients.sh).
//
// Frame and units: glTF is metres with +Y up and the front of an asset facing +Z. The model frame is
// millimetres with x to the subject's left (image right in a frontal view), y up and z out of the face
// towards the camera (the renderer's frontal pose, formats/fit_file.h), so positions and deltas are the
// model's times 0.001 and the axes stay as they are; the origin stays the model's origin, so a pose of a fit
// file (rotation, then translation_mm / 1000) places the mesh in the camera frame of the renderer (camera at
// the origin looking down -z, OpenGL convention as in glTF cameras).
//
// Contents: one scene, one node "face", one mesh of one triangle primitive (counter-clockwise front faces,
// double-sided material) with POSITION, NORMAL (area-weighted vertex normals, ComputeVertexNormals), COLOR_0
// and indices. COLOR_0 is linear RGB as glTF requires: the albedo (display values, written straight to PNG
// by our renderer) clamped to 0..1 and converted with the sRGB transfer function, so a client that shows
// linear colours through an sRGB output shows the albedo as our renderer does.
//
// Morph targets, in this order, each a POSITION delta (and a NORMAL delta: the normals of base + delta
// minus those of the base, a client renormalises) and named in mesh.extras.targetNames (three.js'
// morphTargetDictionary, Blender's shape keys):
//   - one per labelled expression example of the model (/reanimate/expressionExamples, e.g. "aa", "open-1"),
//     named by its label: weight 1 adds E gamma_label, the offset that mm-render --expression LABEL gives;
//   - "expression_0".. for the leading expression components: weight 1 = +1 standard deviation
//     (delta = sigma_k e_k, section 2.5);
//   - "identity_0".. for the leading shape components, likewise +1 standard deviation (sigma_k s_k).
// The model is linear, so the deltas are the same whichever instance is the base, and weights of several
// targets add as coefficients do (for the components: weight w = coefficient w sigma_k). All weights are 0
// in the file: the base is the instance.
#pragma once

#include <Eigen/Core>
#include <string>
#include <vector>

#include "runtime/model/morphable_model.h"

namespace mm {

struct GltfExportOptions {
  bool expression_examples = true;              // one target per labelled expression example
  int expression_components = -1;               // the leading K expression components as targets; -1: all, 0: none
  int identity_components = 0;                  // the leading K shape components as targets; 0: none
  bool normal_deltas = true;                    // NORMAL deltas besides the POSITION deltas
  std::string generator = "reanimate runtime";  // asset.generator (a tool puts its version line here)

  void Check() const;  // expression_components >= -1, identity_components >= 0
};

// A morph target in the model frame (millimetres), before the conversion to metres.
struct GltfMorphTarget {
  std::string name;
  Eigen::Matrix3Xf position_delta_mm;  // 3 by #N
};

// The targets of `model` that `options` asks for (in the order above). Throws OptionsError for more
// components than the model has, or a name used twice (an example labelled "expression_0").
std::vector<GltfMorphTarget> ModelMorphTargets(const MorphableModel& model, const GltfExportOptions& options);

// The .glb bytes of `instance` (3 by #N vertices in mm, albedo) with `triangles` (3 by #T) and `targets`.
// Throws OptionsError for sizes that do not match or a non-finite vertex.
std::string EncodeGlb(const Instance& instance, const Eigen::Matrix3Xi& triangles,
                      const std::vector<GltfMorphTarget>& targets, const GltfExportOptions& options);

// ModelMorphTargets + EncodeGlb, written atomically (formats/atomic_file.h; "-" is standard output).
void WriteGlb(const MorphableModel& model, const Instance& instance, const GltfExportOptions& options,
              const std::string& path);

}  // namespace mm
