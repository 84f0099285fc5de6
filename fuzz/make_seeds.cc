// mm-fuzz-seeds DIR: writes small valid files of the formats that have no sample in data-samples/ (track,
// correspondence, scan, meshes, coefficients, WAV, images) into DIR/<harness>/, through the toolkit's own
// writers where there is one. fuzz/corpus/ holds its output (`cmake --build build --target mm-fuzz-seeds`,
// then `build/fuzz/mm-fuzz-seeds fuzz/corpus`; the HDF5 files differ in their stored times only).
#include <cmath>
#include <cstdint>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <opencv2/imgcodecs.hpp>
#include <string>
#include <vector>

#include "builder/core/mesh_io.h"
#include "formats/correspondence_file.h"
#include "formats/error.h"
#include "formats/scan.h"
#include "formats/wav.h"
#include "fuzz/fuzz_targets.h"
#include "runtime/model/instance_io.h"
#include "tests/formats/track_sample.h"

namespace mm {
namespace {

void WriteBytes(const std::filesystem::path& path, const std::string& bytes) {
  std::ofstream out(path, std::ios::binary | std::ios::trunc);
  out << bytes;
  if (!out) throw FormatError(path.string(), "file", "writable", "not written");
}

// A 4 x 4 colour image, encoded (".png" or ".jpg").
std::string SmallImage(const std::string& extension, int type) {
  cv::Mat image(4, 4, type);
  for (int i = 0; i < image.rows; ++i) {
    for (int j = 0; j < image.cols; ++j) {
      for (int c = 0; c < image.channels(); ++c) {
        const int value = (40 * i + 60 * j + 90 * c) % 256;
        if (image.depth() == CV_16U) {
          image.ptr<std::uint16_t>(i)[j * image.channels() + c] = static_cast<std::uint16_t>(257 * value);
        } else {
          image.ptr<std::uint8_t>(i)[j * image.channels() + c] = static_cast<std::uint8_t>(value);
        }
      }
    }
  }
  std::vector<std::uint8_t> bytes;
  cv::imencode(extension, image, bytes);
  return std::string(bytes.begin(), bytes.end());
}

void Put16(std::string* s, int v) {
  s->push_back(static_cast<char>(v & 255));
  s->push_back(static_cast<char>((v >> 8) & 255));
}
void Put32(std::string* s, std::uint32_t v) {
  for (int k = 0; k < 4; ++k) s->push_back(static_cast<char>((v >> (8 * k)) & 255));
}

// RIFF/WAVE with `frames` frames of a ramp: format tag 1 (PCM) or 3 (float), optionally wrapped in
// WAVE_FORMAT_EXTENSIBLE, and an extra "LIST" chunk before the data.
std::string Wav(int tag, int channels, int bits, int rate_hz, int frames, bool extensible, bool extra_chunk) {
  std::string fmt;
  Put16(&fmt, extensible ? 0xFFFE : tag);
  Put16(&fmt, channels);
  Put32(&fmt, static_cast<std::uint32_t>(rate_hz));
  Put32(&fmt, static_cast<std::uint32_t>(rate_hz * channels * bits / 8));
  Put16(&fmt, channels * bits / 8);
  Put16(&fmt, bits);
  if (extensible) {
    Put16(&fmt, 22);
    Put16(&fmt, bits);
    Put32(&fmt, 0);  // channel mask
    Put16(&fmt, tag);
    fmt += std::string("\x00\x00\x00\x00\x10\x00\x80\x00\x00\xAA\x00\x38\x9B\x71", 14);
  }
  std::string data;
  for (int f = 0; f < frames; ++f) {
    for (int c = 0; c < channels; ++c) {
      const double x = std::sin(0.3 * f + c);
      if (tag == 3 && bits == 32) {
        const float v = static_cast<float>(x);
        data.append(reinterpret_cast<const char*>(&v), 4);
      } else if (tag == 3) {
        data.append(reinterpret_cast<const char*>(&x), 8);
      } else if (bits == 8) {
        data.push_back(static_cast<char>(128 + static_cast<int>(100 * x)));
      } else {
        const std::int64_t v = static_cast<std::int64_t>(x * 0.5 * std::pow(2.0, bits - 1));
        for (int k = 0; k < bits / 8; ++k) data.push_back(static_cast<char>((v >> (8 * k)) & 255));
      }
    }
  }
  std::string body = "WAVEfmt ";
  Put32(&body, static_cast<std::uint32_t>(fmt.size()));
  body += fmt;
  if (extra_chunk) {
    body += "LIST";
    Put32(&body, 4);
    body += "INFO";
  }
  body += "data";
  Put32(&body, static_cast<std::uint32_t>(data.size()));
  body += data;
  std::string riff = "RIFF";
  Put32(&riff, static_cast<std::uint32_t>(body.size()));
  return riff + body;
}

CorrespondenceFile SmallCorrespondence(bool optional_parts) {
  CorrespondenceFile c;
  c.reference_path = "scans/reference.exr";
  c.reference_sha256 = std::string(64, 'a');
  c.reference_height = 6;
  c.reference_width = 8;
  c.scan_path = "scans/subject-01-aa.exr";
  c.scan_sha256 = std::string(64, 'b');
  c.scan_height = 6;
  c.scan_width = 8;
  c.scan_label = "aa";
  c.subject_id = "subject-01";
  const int n = 4;
  c.reference_pixel.resize(2, n);
  c.scan_pixel.resize(2, n);
  c.shape_mm.resize(3, n);
  c.color.resize(3, n);
  for (int k = 0; k < n; ++k) {
    c.reference_pixel.col(k) << 1.0f + static_cast<float>(k), 2.0f + static_cast<float>(k);
    c.scan_pixel.col(k) = c.reference_pixel.col(k) + Eigen::Vector2f(0.5f, -0.25f);
    c.shape_mm.col(k) << -10.0f + static_cast<float>(k), 20.0f, 90.0f;
    c.color.col(k) << 0.2f * static_cast<float>(k), 0.5f, 0.25f;
    c.measured.push_back(k == 3 ? 0 : 1);
  }
  c.stats.measured_fraction = 0.75;
  if (optional_parts) {
    c.triangles.resize(3, 2);
    c.triangles << 0, 1, 1, 2, 2, 3;
    for (int i = 0; i < 6 * 8; ++i) {
      c.flow_d_row.push_back(0.5f);
      c.flow_d_col.push_back(-0.25f);
      c.flow_confidence.push_back(static_cast<float>(i % 3));
    }
    c.evaluation = CorrespondenceEvaluation{0.5, 1.0, 3};
  }
  return c;
}

CylindricalScan SmallScan(int rows, int cols) {
  CylindricalScan scan;
  scan.Resize(rows, cols);
  scan.radians_per_phi_step = static_cast<float>(2 * M_PI / cols);
  scan.subject_id = "subject-01";
  for (int i = 0; i < rows; ++i) {
    for (int j = 0; j < cols; ++j) {
      const std::size_t k = scan.index(i, j);
      scan.valid[k] = (i + j) % 5 == 0 ? 0 : 1;
      scan.radius_mm[k] = scan.valid[k] ? 80.0f + static_cast<float>(i) : 0.0f;
      scan.red[k] = scan.valid[k] ? 0.5f : 0.0f;
      scan.green[k] = scan.valid[k] ? static_cast<float>(j) / cols : 0.0f;
      scan.blue[k] = scan.valid[k] ? 0.25f : 0.0f;
    }
  }
  return scan;
}

void Run(const std::filesystem::path& out) {
  for (const char* harness : {"track", "correspondence", "scan_exr", "obj", "ply", "coefficients", "wav", "image"}) {
    std::filesystem::create_directories(out / harness);
  }
  WriteTrackFile(testing::MakeTrack(4), (out / "track" / "track.h5").string());
  WriteTrackFile(testing::MakeTrack(0), (out / "track" / "track-no-texture.h5").string());
  WriteCorrespondenceFile(SmallCorrespondence(false), (out / "correspondence" / "minimal.h5").string());
  WriteCorrespondenceFile(SmallCorrespondence(true), (out / "correspondence" / "flow.h5").string());
  WriteScan(SmallScan(4, 8), (out / "scan_exr" / "scan-4x8.exr").string());
  WriteScan(SmallScan(8, 16), (out / "scan_exr" / "scan-8x16.exr").string());

  // Meshes: the multi-file inputs of FuzzObj and FuzzPly (fuzz/fuzz_targets.h).
  const std::string separator = fuzz::kFileSeparator;
  const std::string texture = SmallImage(".png", CV_8UC3);
  const std::string obj =
      "# a textured square and a coloured triangle\nmtllib mesh.mtl\nv 0 0 0\nv 100 0 0\nv 100 100 0\nv 0 100 0\n"
      "vt 0 0\nvt 1 0\nvt 1 1\nvt 0 1\nvn 0 0 1\nusemtl skin\nf 1/1/1 2/2/1 3/3/1 4/4/1\nf -4/-4 -2/-2 -1/-1\n";
  const std::string mtl = "newmtl skin\nKd 1 1 1\nmap_Kd texture.png\n";
  WriteBytes(out / "obj" / "textured.obj", obj + separator + mtl + separator + texture);
  WriteBytes(out / "obj" / "colored.obj",
             "v 0 0 0 1 0 0\nv 0.1 0 0 0 1 0\nv 0 0.1 0 0 0 1\nv 0 0 0.1 255 128 0\nf 1 2 3\nf 1//1 3//1 4//1\n");
  WriteBytes(out / "ply" / "textured-ascii.ply",
             "ply\nformat ascii 1.0\ncomment TextureFile texture.png\nelement vertex 4\nproperty float x\n"
             "property float y\nproperty float z\nproperty float s\nproperty float t\nproperty uchar red\n"
             "property uchar green\nproperty uchar blue\nelement face 2\nproperty list uchar int vertex_indices\n"
             "element extra 1\nproperty list uchar float values\nend_header\n0 0 0 0 0 255 0 0\n"
             "10 0 0 1 0 0 255 0\n10 10 0 1 1 0 0 255\n0 10 0 0 1 9 9 9\n3 0 1 2\n4 0 2 3 1\n2 0.5 0.25\n" +
                 separator + texture);
  TriMesh mesh;
  mesh.positions_mm = {{0, 0, 0}, {50, 0, 0}, {0, 50, 0}, {0, 0, 50}};
  mesh.colors = {{1, 0, 0}, {0, 1, 0}, {0, 0, 1}, {0.5f, 0.5f, 0.5f}};
  mesh.triangles = {{0, 1, 2}, {0, 2, 3}, {0, 3, 1}};
  WritePly(mesh, (out / "ply" / "binary.ply").string());

  Coefficients c;
  c.shape = Eigen::VectorXf::LinSpaced(4, -1, 1);
  c.color = Eigen::VectorXf::Constant(2, 0.5f);
  c.expression = Eigen::VectorXf::Zero(3);
  WriteCoefficientsJson(c, (out / "coefficients" / "full.json").string());
  WriteBytes(out / "coefficients" / "shape-only.json", "{\"shape\": [0.5, -2e-3, 1E2]}\n");

  Audio audio;
  audio.sample_rate_hz = 16000;
  for (int i = 0; i < 64; ++i) audio.samples.push_back(0.5f * std::sin(0.2f * static_cast<float>(i)));
  WriteWav(audio, (out / "wav" / "pcm16-mono.wav").string());
  WriteBytes(out / "wav" / "pcm8-stereo.wav", Wav(1, 2, 8, 8000, 16, false, true));
  WriteBytes(out / "wav" / "pcm24.wav", Wav(1, 1, 24, 22050, 16, false, false));
  WriteBytes(out / "wav" / "pcm32-extensible.wav", Wav(1, 2, 32, 44100, 8, true, false));
  WriteBytes(out / "wav" / "float32.wav", Wav(3, 1, 32, 48000, 16, false, false));
  WriteBytes(out / "wav" / "float64-extensible.wav", Wav(3, 1, 64, 48000, 8, true, false));

  WriteBytes(out / "image" / "bgr.png", texture);
  WriteBytes(out / "image" / "grey.png", SmallImage(".png", CV_8UC1));
  WriteBytes(out / "image" / "bgra.png", SmallImage(".png", CV_8UC4));
  WriteBytes(out / "image" / "16bit.png", SmallImage(".png", CV_16UC3));
  WriteBytes(out / "image" / "bgr.jpg", SmallImage(".jpg", CV_8UC3));
  WriteBytes(out / "image" / "grey.jpg", SmallImage(".jpg", CV_8UC1));
}

}  // namespace
}  // namespace mm

int main(int argc, char** argv) {
  if (argc != 2) {
    std::fprintf(stderr, "usage: mm-fuzz-seeds DIR\n");
    return 2;
  }
  try {
    mm::Run(argv[1]);
  } catch (const std::exception& e) {
    std::fprintf(stderr, "mm-fuzz-seeds: %s\n", e.what());
    return 1;
  }
  return 0;
}
