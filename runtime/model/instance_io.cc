#include "runtime/model/instance_io.h"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <nlohmann/json.hpp>
#include <opencv2/imgcodecs.hpp>
#include <sstream>

#include "formats/atomic_file.h"
#include "formats/error.h"
#include "formats/image_io.h"

namespace mm {

namespace {

constexpr const char* kCoefficientsFormat = "mm-coefficients";
// Coefficients are in units of each component's standard deviation; beyond this no face is meant.
constexpr double kMaxCoefficient = 1000;

Eigen::VectorXf ReadArray(const nlohmann::json& doc, const char* key, const std::string& path) {
  if (!doc.contains(key)) return Eigen::VectorXf();
  const nlohmann::json& a = doc[key];
  if (!a.is_array()) throw FormatError(path, key, "an array of numbers", a.type_name());
  Eigen::VectorXf v(static_cast<int>(a.size()));
  for (std::size_t i = 0; i < a.size(); ++i) {
    if (!a[i].is_number()) {
      throw FormatError(path, std::string(key) + "[" + std::to_string(i) + "]", "a number", a[i].type_name());
    }
    const double value = a[i].get<double>();
    if (!(std::abs(value) <= kMaxCoefficient)) {
      throw FormatError(path, std::string(key) + "[" + std::to_string(i) + "]",
                        "a coefficient within +-" + std::to_string(static_cast<int>(kMaxCoefficient)) + " sigma",
                        a[i].dump());
    }
    v[static_cast<int>(i)] = static_cast<float>(value);
  }
  return v;
}

std::uint8_t ToByte(float c) {
  return static_cast<std::uint8_t>(std::lround(255.0f * std::min(1.0f, std::max(0.0f, c))));
}

}  // namespace

Coefficients ReadCoefficientsJson(const std::string& path) {
  const std::string text = ReadFileBytes(path);
  nlohmann::json doc;
  try {
    doc = nlohmann::json::parse(text);
  } catch (const nlohmann::json::exception& e) {
    throw FormatError(path, "JSON", "valid JSON", std::string(e.what()));
  }
  if (!doc.is_object()) throw FormatError(path, "document", "a JSON object", doc.type_name());
  if (doc.contains("format") && doc["format"] != kCoefficientsFormat) {
    throw FormatError(path, "format", std::string("\"") + kCoefficientsFormat + "\"", doc["format"].dump());
  }
  // A misspelt key ({"shap": [1]}) would silently leave the mean face: every key must be one of ours.
  for (const auto& item : doc.items()) {
    const std::string& key = item.key();
    if (key != "format" && key != "shape" && key != "color" && key != "expression") {
      throw FormatError(path, "key \"" + key + "\"", "one of \"format\", \"shape\", \"color\", \"expression\"",
                        "an unknown key");
    }
  }
  Coefficients c;
  c.shape = ReadArray(doc, "shape", path);
  c.color = ReadArray(doc, "color", path);
  c.expression = ReadArray(doc, "expression", path);
  return c;
}

void WriteCoefficientsJson(const Coefficients& c, const std::string& path) {
  auto array = [](const Eigen::VectorXf& v) {
    nlohmann::json a = nlohmann::json::array();
    for (int i = 0; i < v.size(); ++i) a.push_back(v[i]);
    return a;
  };
  nlohmann::json doc;
  doc["format"] = kCoefficientsFormat;
  doc["shape"] = array(c.shape);
  doc["color"] = array(c.color);
  doc["expression"] = array(c.expression);
  WriteFileAtomically(path, doc.dump(1) + "\n");
}

void WriteInstanceMesh(const Instance& instance, const Eigen::Matrix3Xi& triangles, const std::string& path) {
  const std::string ext = std::filesystem::path(path).extension().string();
  const int n = static_cast<int>(instance.vertices.cols());
  std::ostringstream out;
  out.precision(9);
  if (ext == ".ply") {
    out << "ply\nformat ascii 1.0\ncomment written by the reanimate runtime\nelement vertex " << n
        << "\nproperty float x\nproperty float y\nproperty float z\nproperty uchar red\nproperty uchar green\n"
           "property uchar blue\nelement face "
        << triangles.cols() << "\nproperty list uchar int vertex_indices\nend_header\n";
    for (int v = 0; v < n; ++v) {
      out << instance.vertices(0, v) << ' ' << instance.vertices(1, v) << ' ' << instance.vertices(2, v) << ' '
          << int(ToByte(instance.albedo(0, v))) << ' ' << int(ToByte(instance.albedo(1, v))) << ' '
          << int(ToByte(instance.albedo(2, v))) << '\n';
    }
    for (int t = 0; t < triangles.cols(); ++t) {
      out << "3 " << triangles(0, t) << ' ' << triangles(1, t) << ' ' << triangles(2, t) << '\n';
    }
  } else if (ext == ".obj") {
    out << "# written by the reanimate runtime; vertex colours r g b in 0..1 after the position\n";
    for (int v = 0; v < n; ++v) {
      out << "v " << instance.vertices(0, v) << ' ' << instance.vertices(1, v) << ' ' << instance.vertices(2, v);
      for (int k = 0; k < 3; ++k) out << ' ' << ToByte(instance.albedo(k, v)) / 255.0f;
      out << '\n';
    }
    for (int t = 0; t < triangles.cols(); ++t) {
      out << "f " << triangles(0, t) + 1 << ' ' << triangles(1, t) + 1 << ' ' << triangles(2, t) + 1 << '\n';
    }
  } else {
    throw OptionsError("mesh path: \"" + path + "\" has extension \"" + ext + "\"; must be .ply or .obj");
  }
  WriteFileAtomically(path, out.str());
}

cv::Mat ReadImageFile(const std::string& path) {
  cv::Mat image = ReadImage(path, cv::IMREAD_UNCHANGED);
  if (image.depth() != CV_8U) {
    throw FormatError(path, "image", "8 bits per channel", std::to_string(8 * image.elemSize1()) + " bits");
  }
  if (image.channels() == 2) throw FormatError(path, "image", "grey, RGB or RGBA", "2 channels");
  return image;
}

void WritePngAtomically(const cv::Mat& image, const std::string& path) {
  const std::filesystem::path target(path);
  if (!IsStandardOutput(path) && target.extension() != ".png") {
    throw FormatError(path, "file name", "a .png extension", target.extension().string());
  }
  WritePng(path, image);
}

}  // namespace mm
