#include "builder/core/mesh_io.h"

#include <algorithm>
#include <array>
#include <cmath>
#include <cstdio>
#include <cstring>
#include <filesystem>
#include <limits>
#include <opencv2/imgcodecs.hpp>
#include <sstream>
#include <unordered_set>

#include "formats/atomic_file.h"
#include "formats/error.h"
#include "formats/image_io.h"

namespace mm {

namespace {

bool EndsWith(const std::string& s, const std::string& suffix) {
  return s.size() >= suffix.size() && s.compare(s.size() - suffix.size(), suffix.size(), suffix) == 0;
}

std::string Lower(std::string s) {
  std::transform(s.begin(), s.end(), s.begin(), [](unsigned char c) { return static_cast<char>(std::tolower(c)); });
  return s;
}

// The file's bytes, decompressed when the name ends in .gz.
std::string LoadBytes(const std::string& path) {
  CheckReadableFile(path);
  if (!EndsWith(Lower(path), ".gz")) return ReadFileBytes(path);
  std::string quoted = "'";
  for (char c : path) quoted += c == '\'' ? std::string("'\\''") : std::string(1, c);
  quoted += "'";
  FILE* pipe = ::popen(("gzip -dc " + quoted + " 2>/dev/null").c_str(), "r");
  if (!pipe) throw FormatError(path, "gzip stream", "a file gzip -dc can read", "gzip could not be started");
  std::string out;
  std::array<char, 1 << 16> buffer{};
  std::size_t n = 0;
  while ((n = std::fread(buffer.data(), 1, buffer.size(), pipe)) > 0) out.append(buffer.data(), n);
  const int status = ::pclose(pipe);
  if (status != 0 || out.empty())
    throw FormatError(path, "gzip stream", "valid gzip data", "a damaged or empty stream");
  return out;
}

std::string BaseName(const std::string& path) {
  std::string p = path;
  if (EndsWith(Lower(p), ".gz")) p.resize(p.size() - 3);
  return p;
}

float SrgbToLinear(float c) {
  c = std::clamp(c, 0.0f, 1.0f);
  return c <= 0.04045f ? c / 12.92f : std::pow((c + 0.055f) / 1.055f, 2.4f);
}

cv::Mat LoadTexture(const std::string& mesh_path, const std::string& image_name, const std::string& item) {
  const std::filesystem::path p = std::filesystem::path(mesh_path).parent_path() / image_name;
  try {
    return ReadImage(p.string(), cv::IMREAD_COLOR);
  } catch (const FormatError& e) {
    throw FormatError(mesh_path, item, "a readable image " + p.string(), e.found());
  }
}

void Validate(const TriMesh& mesh, const std::string& path) {
  if (mesh.positions_mm.empty()) throw FormatError(path, "vertices", "at least 3", "none");
  if (mesh.triangles.empty()) throw FormatError(path, "faces", "at least 1 polygon", "none");
  const int n = static_cast<int>(mesh.positions_mm.size());
  for (std::size_t f = 0; f < mesh.triangles.size(); ++f) {
    for (int k = 0; k < 3; ++k) {
      if (mesh.triangles[f][k] < 0 || mesh.triangles[f][k] >= n) {
        throw FormatError(path, "face " + std::to_string(f), "vertex indices in 0.." + std::to_string(n - 1),
                          std::to_string(mesh.triangles[f][k]));
      }
    }
  }
  for (const Eigen::Vector3f& p : mesh.positions_mm) {
    if (!p.allFinite()) throw FormatError(path, "vertex position", "finite numbers", "nan or inf");
  }
}

TriMesh ReadObj(const std::string& path, const std::string& text) {
  TriMesh mesh;
  std::vector<Eigen::Vector3f> colors;
  bool all_colored = true;
  std::string texture_name;
  std::istringstream in(text);
  std::string line;
  int line_no = 0;
  std::string mtllib;
  while (std::getline(in, line)) {
    ++line_no;
    if (line.empty() || line[0] == '#') continue;
    std::istringstream ls(line);
    std::string tag;
    ls >> tag;
    if (tag == "v") {
      double x, y, z;
      if (!(ls >> x >> y >> z)) throw FormatError(path, "line " + std::to_string(line_no), "v x y z", line);
      mesh.positions_mm.emplace_back(static_cast<float>(x), static_cast<float>(y), static_cast<float>(z));
      double r, g, b;
      if (ls >> r >> g >> b) {
        if (r > 1.0 || g > 1.0 || b > 1.0) r /= 255.0, g /= 255.0, b /= 255.0;
        colors.emplace_back(SrgbToLinear(static_cast<float>(r)), SrgbToLinear(static_cast<float>(g)),
                            SrgbToLinear(static_cast<float>(b)));
      } else {
        all_colored = false;
      }
    } else if (tag == "vt") {
      double u, v;
      if (!(ls >> u >> v)) throw FormatError(path, "line " + std::to_string(line_no), "vt u v", line);
      mesh.texcoords.emplace_back(static_cast<float>(u), static_cast<float>(v));
    } else if (tag == "f") {
      std::vector<int> vi, ti;
      std::string corner;
      while (ls >> corner) {
        int v = 0, t = 0;
        const std::size_t s1 = corner.find('/');
        try {
          v = std::stoi(corner.substr(0, s1));
          if (s1 != std::string::npos) {
            const std::size_t s2 = corner.find('/', s1 + 1);
            const std::string ts = corner.substr(s1 + 1, s2 == std::string::npos ? std::string::npos : s2 - s1 - 1);
            if (!ts.empty()) t = std::stoi(ts);
          }
        } catch (const std::exception&) {
          throw FormatError(path, "line " + std::to_string(line_no), "f v[/vt[/vn]] ...", line);
        }
        vi.push_back(v < 0 ? static_cast<int>(mesh.positions_mm.size()) + v : v - 1);
        ti.push_back(t < 0 ? static_cast<int>(mesh.texcoords.size()) + t : t - 1);
      }
      if (vi.size() < 3) throw FormatError(path, "line " + std::to_string(line_no), "a face of >= 3 corners", line);
      for (std::size_t k = 1; k + 1 < vi.size(); ++k) {
        mesh.triangles.emplace_back(vi[0], vi[k], vi[k + 1]);
        mesh.triangle_texcoords.emplace_back(ti[0], ti[k], ti[k + 1]);
      }
    } else if (tag == "mtllib") {
      std::getline(ls >> std::ws, mtllib);
    }
  }
  if (all_colored && colors.size() == mesh.positions_mm.size()) mesh.colors = colors;
  // Texture from the material library, when both the library and its image exist.
  bool uv_ok = !mesh.texcoords.empty();
  for (const Eigen::Vector3i& t : mesh.triangle_texcoords) {
    for (int k = 0; k < 3; ++k) uv_ok = uv_ok && t[k] >= 0 && t[k] < static_cast<int>(mesh.texcoords.size());
  }
  if (!uv_ok) {
    mesh.triangle_texcoords.clear();
  } else if (!mtllib.empty()) {
    const std::filesystem::path mtl = std::filesystem::path(path).parent_path() / mtllib;
    std::error_code ec;
    if (std::filesystem::is_regular_file(mtl, ec)) {
      std::istringstream m(ReadFileBytes(mtl.string()));
      while (std::getline(m, line)) {
        std::istringstream ls(line);
        std::string tag;
        ls >> tag;
        if (tag == "map_Kd") {
          std::getline(ls >> std::ws, texture_name);
          break;
        }
      }
      if (!texture_name.empty()) mesh.texture = LoadTexture(mtl.string(), texture_name, "map_Kd");
    }
  }
  Validate(mesh, path);
  return mesh;
}

// ---- PLY ----

struct PlyProperty {
  std::string name, type, count_type;  // count_type set for lists
};
struct PlyElement {
  std::string name;
  std::size_t count = 0;
  std::vector<PlyProperty> props;
};

std::size_t TypeSize(const std::string& t) {
  if (t == "char" || t == "uchar" || t == "int8" || t == "uint8") return 1;
  if (t == "short" || t == "ushort" || t == "int16" || t == "uint16") return 2;
  if (t == "int" || t == "uint" || t == "float" || t == "int32" || t == "uint32" || t == "float32") return 4;
  if (t == "double" || t == "float64") return 8;
  return 0;
}

double ReadBinary(const char*& p, const char* end, const std::string& t, const std::string& path) {
  const std::size_t n = TypeSize(t);
  if (n == 0) throw FormatError(path, "property type", "a PLY scalar type", t);
  if (static_cast<std::size_t>(end - p) < n)
    throw FormatError(path, "binary body", "all declared elements", "truncated data");
  double v = 0;
  if (t == "char" || t == "int8")
    v = *reinterpret_cast<const std::int8_t*>(p);
  else if (t == "uchar" || t == "uint8")
    v = *reinterpret_cast<const std::uint8_t*>(p);
  else if (t == "short" || t == "int16") {
    std::int16_t x;
    std::memcpy(&x, p, 2);
    v = x;
  } else if (t == "ushort" || t == "uint16") {
    std::uint16_t x;
    std::memcpy(&x, p, 2);
    v = x;
  } else if (t == "int" || t == "int32") {
    std::int32_t x;
    std::memcpy(&x, p, 4);
    v = x;
  } else if (t == "uint" || t == "uint32") {
    std::uint32_t x;
    std::memcpy(&x, p, 4);
    v = x;
  } else if (t == "float" || t == "float32") {
    float x;
    std::memcpy(&x, p, 4);
    v = x;
  } else {
    double x;
    std::memcpy(&x, p, 8);
    v = x;
  }
  p += n;
  return v;
}

// What the header declares, and where the body starts.
struct PlyHeader {
  std::string format;        // "ascii" or "binary_little_endian" (checked)
  std::string texture_file;  // "comment TextureFile NAME", or empty
  std::vector<PlyElement> elements;
  std::size_t body = 0;  // offset of the body in the file's bytes
};

// The header: "ply" ... "end_header", its elements and their properties, the format (ascii or binary
// little-endian, else FormatError) and the texture comment.
PlyHeader ReadPlyHeader(const std::string& path, const std::string& bytes) {
  const std::size_t header_end = bytes.find("end_header");
  if (bytes.compare(0, 3, "ply") != 0 || header_end == std::string::npos) {
    throw FormatError(path, "header", "\"ply\" ... \"end_header\"", "no PLY header");
  }
  PlyHeader h;
  std::istringstream header(bytes.substr(0, header_end));
  std::string line;
  while (std::getline(header, line)) {
    std::istringstream ls(line);
    std::string tag;
    ls >> tag;
    if (tag == "format") {
      ls >> h.format;
    } else if (tag == "element") {
      PlyElement e;
      std::string count;
      ls >> e.name >> count;
      // Every element takes at least one byte of the body, so a count beyond the file's size is damage (a
      // "-1" would otherwise wrap to 2^64 - 1 iterations).
      const bool digits = !count.empty() && count.size() <= 19 &&
                          std::all_of(count.begin(), count.end(), [](char c) { return c >= '0' && c <= '9'; });
      if (!digits || std::stoull(count) > bytes.size()) {
        throw FormatError(path, "element " + e.name + " count",
                          "a whole number of at most the file's " + std::to_string(bytes.size()) + " bytes",
                          QuotedExcerpt(count));
      }
      e.count = static_cast<std::size_t>(std::stoull(count));
      h.elements.push_back(e);
    } else if (tag == "property" && !h.elements.empty()) {
      PlyProperty p;
      std::string t;
      ls >> t;
      if (t == "list") {
        ls >> p.count_type >> p.type >> p.name;
      } else {
        p.type = t;
        ls >> p.name;
      }
      h.elements.back().props.push_back(p);
    } else if (tag == "comment") {
      std::string word;
      ls >> word;
      if (word == "TextureFile") std::getline(ls >> std::ws, h.texture_file);
    }
  }
  if (h.format != "ascii" && h.format != "binary_little_endian") {
    throw FormatError(path, "format", "ascii or binary_little_endian", h.format.empty() ? "none" : h.format);
  }
  const std::size_t body = bytes.find('\n', header_end);
  h.body = body == std::string::npos ? bytes.size() : body + 1;
  return h;
}

// The body's numbers one at a time, in file order: ascii text or binary little-endian.
class PlyValues {
 public:
  PlyValues(const std::string& path, const std::string& bytes, const PlyHeader& header)
      : path_(path),
        ascii_mode_(header.format == "ascii"),
        p_(bytes.data() + header.body),
        end_(bytes.data() + bytes.size()),
        ascii_(ascii_mode_ ? bytes.substr(header.body) : std::string()) {}

  // The next value, of PLY scalar type `type` (used by the binary body only). FormatError at the end.
  double Next(const std::string& type) { return ascii_mode_ ? NextAscii() : NextBinary(type); }

 private:
  double NextAscii() {
    double v;
    if (!(ascii_ >> v)) throw FormatError(path_, "ascii body", "all declared elements", "fewer numbers");
    return v;
  }
  double NextBinary(const std::string& type) { return ReadBinary(p_, end_, type, path_); }

  const std::string& path_;
  const bool ascii_mode_;
  const char* p_;
  const char* end_;
  std::istringstream ascii_;
};

// A list count or a vertex index of the body: a whole number within int's range (a cast of anything else
// would be undefined behaviour), else FormatError.
int PlyInteger(double v, const std::string& path, const std::string& item) {
  if (!(v >= std::numeric_limits<int>::min() && v <= std::numeric_limits<int>::max()) || v != std::floor(v)) {
    throw FormatError(path, item, "a whole number within int's range", std::to_string(v));
  }
  return static_cast<int>(v);
}

// Skips one property of an element: a scalar, or a list with its count.
void SkipPlyProperty(const PlyProperty& prop, const std::string& path, PlyValues* values) {
  if (!prop.count_type.empty()) {
    const int n = PlyInteger(values->Next(prop.count_type), path, "list count of " + prop.name);
    for (int m = 0; m < n; ++m) values->Next(prop.type);
  } else {
    values->Next(prop.type);
  }
}

// The "vertex" element: positions, vertex colours (red green blue; bytes scaled from 0..255, sRGB to linear)
// and per-vertex texture coordinates (into vertex_uv). Returns whether the element has texture coordinates.
bool ReadPlyVertices(const PlyElement& e, const std::string& path, PlyValues* values, TriMesh* mesh,
                     std::vector<Eigen::Vector2f>* vertex_uv) {
  int ix = -1, iy = -1, iz = -1, ir = -1, ig = -1, ib = -1, iu = -1, iv = -1;
  for (std::size_t k = 0; k < e.props.size(); ++k) {
    const std::string& n = e.props[k].name;
    const int ik = static_cast<int>(k);
    if (n == "x") ix = ik;
    if (n == "y") iy = ik;
    if (n == "z") iz = ik;
    if (n == "red" || n == "r") ir = ik;
    if (n == "green" || n == "g") ig = ik;
    if (n == "blue" || n == "b") ib = ik;
    if (n == "s" || n == "u" || n == "texture_u") iu = ik;
    if (n == "t" || n == "v" || n == "texture_v") iv = ik;
  }
  if (ix < 0 || iy < 0 || iz < 0) throw FormatError(path, "vertex properties", "x, y, z", "some missing");
  const bool has_color = ir >= 0 && ig >= 0 && ib >= 0;
  double color_scale = 1.0;
  if (has_color) color_scale = TypeSize(e.props[static_cast<std::size_t>(ir)].type) == 1 ? 1.0 / 255.0 : 1.0;
  const bool has_uv = iu >= 0 && iv >= 0;
  std::vector<double> values_of(e.props.size());
  const auto at = [&](int k) { return values_of[static_cast<std::size_t>(k)]; };
  for (std::size_t i = 0; i < e.count; ++i) {
    for (std::size_t k = 0; k < e.props.size(); ++k) {
      if (!e.props[k].count_type.empty()) {
        SkipPlyProperty(e.props[k], path, values);
        continue;
      }
      values_of[k] = values->Next(e.props[k].type);
    }
    mesh->positions_mm.emplace_back(static_cast<float>(at(ix)), static_cast<float>(at(iy)), static_cast<float>(at(iz)));
    if (has_color) {
      mesh->colors.emplace_back(SrgbToLinear(static_cast<float>(at(ir) * color_scale)),
                                SrgbToLinear(static_cast<float>(at(ig) * color_scale)),
                                SrgbToLinear(static_cast<float>(at(ib) * color_scale)));
    }
    if (has_uv) vertex_uv->emplace_back(static_cast<float>(at(iu)), static_cast<float>(at(iv)));
  }
  return has_uv;
}

// The "face" element: polygons of "vertex_indices" (or "vertex_index"), fanned into triangles.
void ReadPlyFaces(const PlyElement& e, const std::string& path, PlyValues* values, TriMesh* mesh) {
  for (std::size_t i = 0; i < e.count; ++i) {
    for (const PlyProperty& prop : e.props) {
      if (prop.count_type.empty()) {
        values->Next(prop.type);
        continue;
      }
      if (prop.name != "vertex_indices" && prop.name != "vertex_index") {
        SkipPlyProperty(prop, path, values);
        continue;
      }
      const int n = PlyInteger(values->Next(prop.count_type), path, "face " + std::to_string(i) + " count");
      // Grown while read: a count claiming more values than the file holds ends at the file's end instead
      // of allocating them first.
      std::vector<int> idx;
      idx.reserve(static_cast<std::size_t>(std::clamp(n, 0, 64)));
      for (int m = 0; m < n; ++m) {
        idx.push_back(PlyInteger(values->Next(prop.type), path, "face " + std::to_string(i) + " vertex index"));
      }
      if (n < 3) throw FormatError(path, "face " + std::to_string(i), "at least 3 vertices", std::to_string(n));
      for (int m = 1; m + 1 < n; ++m) {
        mesh->triangles.emplace_back(idx[0], idx[static_cast<std::size_t>(m)], idx[static_cast<std::size_t>(m) + 1]);
      }
    }
  }
}

TriMesh ReadPly(const std::string& path, const std::string& bytes) {
  const PlyHeader header = ReadPlyHeader(path, bytes);
  PlyValues values(path, bytes, header);
  TriMesh mesh;
  std::vector<Eigen::Vector2f> vertex_uv;
  bool has_uv = false;
  for (const PlyElement& e : header.elements) {
    if (e.name == "vertex") {
      has_uv = ReadPlyVertices(e, path, &values, &mesh, &vertex_uv);
    } else if (e.name == "face") {
      ReadPlyFaces(e, path, &values, &mesh);
    } else {
      for (std::size_t i = 0; i < e.count; ++i) {
        for (const PlyProperty& prop : e.props) SkipPlyProperty(prop, path, &values);
      }
    }
  }
  if (has_uv && !header.texture_file.empty()) {
    mesh.texcoords = vertex_uv;
    mesh.triangle_texcoords = mesh.triangles;
    mesh.texture = LoadTexture(path, header.texture_file, "comment TextureFile");
  }
  Validate(mesh, path);
  return mesh;
}

// Drops faces that repeat another face's three vertices (in any order) or use one vertex twice: they add
// no surface, and a hostile file repeating one face 20,000 times made ingest's ray casting 20 times slower.
void RemoveRepeatedFaces(TriMesh* mesh, MeshReadReport* report) {
  struct FaceHash {
    std::size_t operator()(const std::array<int, 3>& t) const {
      std::size_t h = 0;
      for (int i : t) h = h * 0x9E3779B97F4A7C15ull + static_cast<std::size_t>(static_cast<unsigned>(i));
      return h;
    }
  };
  std::unordered_set<std::array<int, 3>, FaceHash> seen;
  seen.reserve(mesh->triangles.size());
  const bool textured = mesh->triangle_texcoords.size() == mesh->triangles.size();
  const bool parts = mesh->triangle_part.size() == mesh->triangles.size();
  std::size_t kept = 0;
  for (std::size_t f = 0; f < mesh->triangles.size(); ++f) {
    Eigen::Vector3i t = mesh->triangles[f];
    std::sort(t.data(), t.data() + 3);
    if (t[0] == t[1] || t[1] == t[2]) {
      ++report->degenerate_faces;
      continue;
    }
    if (!seen.insert({t[0], t[1], t[2]}).second) {
      ++report->duplicate_faces;
      continue;
    }
    mesh->triangles[kept] = mesh->triangles[f];
    if (textured) mesh->triangle_texcoords[kept] = mesh->triangle_texcoords[f];
    if (parts) mesh->triangle_part[kept] = mesh->triangle_part[f];
    ++kept;
  }
  mesh->triangles.resize(kept);
  if (textured) mesh->triangle_texcoords.resize(kept);
  if (parts) mesh->triangle_part.resize(kept);
}

}  // namespace

TriMesh ReadMesh(const std::string& path, MeshReadReport* report) {
  const std::string base = Lower(BaseName(path));
  const std::string bytes = LoadBytes(path);
  TriMesh mesh;
  if (EndsWith(base, ".obj")) {
    mesh = ReadObj(path, bytes);
  } else if (EndsWith(base, ".ply")) {
    mesh = ReadPly(path, bytes);
  } else {
    throw FormatError(path, "file name", "a mesh ending in .obj, .ply, .obj.gz or .ply.gz", "another extension");
  }
  MeshReadReport local;
  MeshReadReport* counts = report != nullptr ? report : &local;
  *counts = MeshReadReport{};
  RemoveRepeatedFaces(&mesh, counts);
  if (mesh.triangles.empty()) throw FormatError(path, "faces", "at least 1 non-degenerate polygon", "none");
  return mesh;
}

void WritePly(const TriMesh& mesh, const std::string& path) {
  std::ostringstream header;
  header << "ply\nformat binary_little_endian 1.0\ncomment units: mm\nelement vertex " << mesh.positions_mm.size()
         << "\nproperty float x\nproperty float y\nproperty float z\n";
  if (mesh.has_colors()) header << "property uchar red\nproperty uchar green\nproperty uchar blue\n";
  header << "element face " << mesh.triangles.size() << "\nproperty list uchar int vertex_indices\nend_header\n";
  std::string bytes = header.str();
  for (std::size_t i = 0; i < mesh.positions_mm.size(); ++i) {
    bytes.append(reinterpret_cast<const char*>(mesh.positions_mm[i].data()), 12);
    if (mesh.has_colors()) {
      for (int k = 0; k < 3; ++k) {
        const float c = std::clamp(mesh.colors[i][k], 0.0f, 1.0f);
        const float s = c <= 0.0031308f ? 12.92f * c : 1.055f * std::pow(c, 1.0f / 2.4f) - 0.055f;
        bytes.push_back(static_cast<char>(static_cast<unsigned char>(std::lround(255.0f * s))));
      }
    }
  }
  for (const Eigen::Vector3i& t : mesh.triangles) {
    bytes.push_back(3);
    bytes.append(reinterpret_cast<const char*>(t.data()), 12);
  }
  WriteFileAtomically(path, bytes);
}

}  // namespace mm
