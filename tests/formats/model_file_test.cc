// The model file: the Basel fixture read with the numbers h5dump prints, our own files written and read back
// identically, the dialects of Basel Face Model files, and one precise error per kind of bad input.
#include "formats/model_file.h"

#include <gtest/gtest.h>

#include <Eigen/QR>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <functional>
#include <random>
#include <sstream>
#include <thread>

#include "formats/error.h"
#include "formats/hdf5_io.h"
#include "formats/schema.h"
#include "formats/sha256.h"
#include "tests/formats/test_util.h"

namespace mm {
namespace {

namespace fs = std::filesystem;

// ------------------------------------------------------------------------------------------ h5dump

bool HaveH5dump() { return std::system("command -v h5dump >/dev/null 2>&1") == 0; }

#define SKIP_WITHOUT_H5DUMP() \
  if (!HaveH5dump()) GTEST_SKIP() << "h5dump (Debian package hdf5-tools) is not installed"

std::string Run(const std::string& command) {
  std::FILE* pipe = ::popen(command.c_str(), "r");
  if (pipe == nullptr) throw std::runtime_error("popen failed: " + command);
  std::string out;
  char buffer[4096];
  size_t got = 0;
  while ((got = std::fread(buffer, 1, sizeof(buffer), pipe)) > 0) out.append(buffer, got);
  const int status = ::pclose(pipe);
  if (status != 0) throw std::runtime_error("command failed (" + std::to_string(status) + "): " + command);
  return out;
}

std::string Quote(const std::string& s) { return "'" + s + "'"; }

// The text between "DATA {" and its closing brace of h5dump's output (numbers, or a string without braces).
std::string DataSection(const std::string& dump, const std::string& what) {
  const auto start = dump.find("DATA {");
  const auto end = start == std::string::npos ? start : dump.find('}', start);
  if (start == std::string::npos || end == std::string::npos || end <= start) {
    throw std::runtime_error("no DATA section in h5dump output for " + what + ":\n" + dump);
  }
  return dump.substr(start + 6, end - start - 6);
}

// All numbers of a dataset as h5dump prints them (row-major; %.9g prints a float32 exactly).
std::vector<double> DumpNumbers(const std::string& file, const std::string& dataset) {
  const std::string dump = Run("h5dump -d " + Quote(dataset) + " -y -w 0 -m %.9g " + Quote(file));
  std::string data = DataSection(dump, dataset);
  for (char& c : data) {
    if (c == ',') c = ' ';
  }
  std::istringstream in(data);
  std::vector<double> values;
  std::string token;
  while (in >> token) {
    if (token == "nan" || token == "-nan") {
      values.push_back(NAN);
    } else {
      values.push_back(std::stod(token));
    }
  }
  return values;
}

// A string dataset's bytes as h5dump writes them in binary mode (without the padding NULs).
std::string DumpString(const std::string& file, const std::string& dataset) {
  const std::string out = testing::TempPath("h5dump-string.bin");
  Run("h5dump -d " + Quote(dataset) + " -b -o " + Quote(out) + " " + Quote(file) + " >/dev/null");
  std::ifstream in(out, std::ios::binary);
  std::stringstream ss;
  ss << in.rdbuf();
  std::string s = ss.str();
  while (!s.empty() && s.back() == '\0') s.pop_back();
  return s;
}

// A one-string attribute as h5dump prints it: the text between the quotes.
std::string DumpStringAttribute(const std::string& file, const std::string& attribute) {
  const std::string data = DataSection(Run("h5dump -a " + Quote(attribute) + " -y -w 0 " + Quote(file)), attribute);
  const auto first = data.find('"');
  const auto last = data.rfind('"');
  if (first == std::string::npos || last == first) throw std::runtime_error("no string in " + data);
  return data.substr(first + 1, last - first - 1);
}

// h5dump's DATATYPE line of a dataset ("H5T_STD_I32LE", "H5T_IEEE_F32LE", "H5T_STRING {").
std::string DumpDatatype(const std::string& file, const std::string& dataset) {
  const std::string dump = Run("h5dump -H -d " + Quote(dataset) + " " + Quote(file));
  const auto at = dump.find("DATATYPE");
  const auto eol = dump.find('\n', at);
  std::string line = dump.substr(at + 8, eol - at - 8);
  line.erase(0, line.find_first_not_of(' '));
  return line;
}
std::string DumpDataspace(const std::string& file, const std::string& dataset) {
  const std::string dump = Run("h5dump -H -d " + Quote(dataset) + " " + Quote(file));
  const auto at = dump.find("DATASPACE");
  const auto eol = dump.find('\n', at);
  std::string line = dump.substr(at + 9, eol - at - 9);
  line.erase(0, line.find_first_not_of(' '));
  return line;
}

template <typename Derived>
void ExpectRowMajorEquals(const std::vector<double>& dumped, const Eigen::DenseBase<Derived>& m,
                          const std::string& what) {
  ASSERT_EQ(dumped.size(), static_cast<size_t>(m.rows() * m.cols())) << what;
  size_t mismatches = 0;
  for (Eigen::Index r = 0; r < m.rows(); ++r) {
    for (Eigen::Index c = 0; c < m.cols(); ++c) {
      const double expected = dumped[static_cast<size_t>(r * m.cols() + c)];
      const double found = static_cast<double>(m(r, c));
      if (static_cast<float>(expected) != static_cast<float>(found) && mismatches++ < 5) {
        ADD_FAILURE() << what << "(" << r << ", " << c << "): h5dump " << expected << ", reader " << found;
      }
    }
  }
  EXPECT_EQ(mismatches, 0u) << what;
}

// The checks a file must pass against h5dump, whoever wrote it: every number the reader returns is the
// number h5dump prints (statismo >= 0.9 files only: no basis conversion).
void ExpectMatchesH5dump(const std::string& file, const ModelFile& model) {
  ASSERT_GE(model.version_major * 100 + model.version_minor, 9);
  EXPECT_EQ(DumpNumbers(file, "/version/majorVersion"), std::vector<double>{double(model.version_major)});
  EXPECT_EQ(DumpNumbers(file, "/version/minorVersion"), std::vector<double>{double(model.version_minor)});
  const std::vector<std::pair<std::string, const PcaBlock*>> blocks = {
      {"/shape", &model.shape},
      {"/color", &model.color},
      {"/expression", model.expression ? &*model.expression : nullptr}};
  for (const auto& [g, block] : blocks) {
    if (block == nullptr) {
      EXPECT_FALSE(h5::File::OpenRead(file).Exists(g)) << g;
      continue;
    }
    SCOPED_TRACE(file + " " + g);
    ExpectRowMajorEquals(DumpNumbers(file, g + "/model/mean"), block->mean, g + "/model/mean");
    ExpectRowMajorEquals(DumpNumbers(file, g + "/model/pcaBasis"), block->basis, g + "/model/pcaBasis");
    ExpectRowMajorEquals(DumpNumbers(file, g + "/model/pcaVariance"), block->variance, g + "/model/pcaVariance");
    EXPECT_EQ(static_cast<float>(DumpNumbers(file, g + "/model/noiseVariance").at(0)), block->noise_variance);
    ExpectRowMajorEquals(DumpNumbers(file, g + "/representer/points"), block->points, g + "/representer/points");
    ExpectRowMajorEquals(DumpNumbers(file, g + "/representer/cells"), block->cells, g + "/representer/cells");
    EXPECT_EQ(DumpNumbers(file, g + "/version/majorVersion").at(0), block->version_major);
    EXPECT_EQ(DumpNumbers(file, g + "/version/minorVersion").at(0), block->version_minor);
    EXPECT_EQ(DumpString(file, g + "/modelinfo/build-time"), block->build_time);
    EXPECT_EQ(DumpStringAttribute(file, g + "/representer/name"), block->representer_name);
  }
  const nlohmann::json landmarks = nlohmann::json::parse(DumpString(file, "/metadata/landmarks/json"));
  ASSERT_EQ(landmarks.size(), model.landmarks.size());
  for (size_t i = 0; i < landmarks.size(); ++i) {
    EXPECT_EQ(landmarks[i]["id"].get<std::string>(), model.landmarks[i].id);
    for (int d = 0; d < 3; ++d) {
      EXPECT_EQ(static_cast<float>(landmarks[i]["coordinates"][static_cast<size_t>(d)].get<double>()),
                model.landmarks[i].coordinates[d]);
    }
    EXPECT_EQ(landmarks[i].value("description", ""), model.landmarks[i].description);
  }
  if (!model.extension) return;
  const ModelExtension& ext = *model.extension;
  const auto as_vector = [](const auto& v) { return std::vector<double>(v.begin(), v.end()); };
  EXPECT_EQ(DumpNumbers(file, "/reanimate/version/majorVersion").at(0), ext.version_major);
  EXPECT_EQ(DumpNumbers(file, "/reanimate/version/minorVersion").at(0), ext.version_minor);
  EXPECT_EQ(DumpStringAttribute(file, "/reanimate/format"), kModelExtensionFormat);
  EXPECT_EQ(DumpNumbers(file, "/reanimate/segments/vertexSegment"), as_vector(ext.vertex_segments));
  EXPECT_EQ(DumpNumbers(file, "/reanimate/teeth/upperTeethVertices"), as_vector(ext.teeth.upper_teeth_vertices));
  EXPECT_EQ(DumpNumbers(file, "/reanimate/teeth/lowerTeethVertices"), as_vector(ext.teeth.lower_teeth_vertices));
  EXPECT_EQ(DumpNumbers(file, "/reanimate/teeth/chinVertex").at(0), ext.teeth.chin_vertex);
  ExpectRowMajorEquals(DumpNumbers(file, "/reanimate/teeth/lowerTeethOffsetFromChin"),
                       ext.teeth.lower_teeth_offset_from_chin_mm, "offset");
  EXPECT_EQ(DumpNumbers(file, "/reanimate/landmarks/ibug68Vertices"), as_vector(ext.ibug68_vertices));
  ExpectRowMajorEquals(DumpNumbers(file, "/reanimate/stddev/shape"), ext.shape_stddev, "stddev/shape");
  ExpectRowMajorEquals(DumpNumbers(file, "/reanimate/stddev/color"), ext.color_stddev, "stddev/color");
  ExpectRowMajorEquals(DumpNumbers(file, "/reanimate/reference/hPhi"), ext.reference_h_phi, "hPhi");
  if (!ext.expression_examples.empty()) {
    Eigen::MatrixXf coefficients(static_cast<Eigen::Index>(ext.expression_examples.size()),
                                 ext.expression_examples[0].coefficients.size());
    for (size_t e = 0; e < ext.expression_examples.size(); ++e) {
      coefficients.row(static_cast<Eigen::Index>(e)) = ext.expression_examples[e].coefficients.transpose();
    }
    ExpectRowMajorEquals(DumpNumbers(file, "/reanimate/expressionExamples/coefficients"), coefficients, "coefficients");
  }
  EXPECT_EQ(DumpString(file, "/reanimate/provenance/options"), ext.provenance.options_json);
}

// ------------------------------------------------------------------------------------------ models

void ExpectBlocksEqual(const PcaBlock& a, const PcaBlock& b, const std::string& what) {
  SCOPED_TRACE(what);
  EXPECT_EQ(a.mean, b.mean);
  EXPECT_EQ(a.basis, b.basis);
  EXPECT_EQ(a.variance, b.variance);
  EXPECT_EQ(a.noise_variance, b.noise_variance);
  EXPECT_EQ(a.build_time, b.build_time);
  EXPECT_EQ(a.points, b.points);
  EXPECT_EQ(a.cells, b.cells);
  EXPECT_EQ(a.representer_name, b.representer_name);
  EXPECT_EQ(a.version_major, b.version_major);
  EXPECT_EQ(a.version_minor, b.version_minor);
}

// Every field (dialect excepted: it describes the file, not the model).
void ExpectModelsEqual(const ModelFile& a, const ModelFile& b) {
  EXPECT_EQ(a.version_major, b.version_major);
  EXPECT_EQ(a.version_minor, b.version_minor);
  ExpectBlocksEqual(a.shape, b.shape, "shape");
  ExpectBlocksEqual(a.color, b.color, "color");
  ASSERT_EQ(a.expression.has_value(), b.expression.has_value());
  if (a.expression) ExpectBlocksEqual(*a.expression, *b.expression, "expression");
  ASSERT_EQ(a.landmarks.size(), b.landmarks.size());
  for (size_t i = 0; i < a.landmarks.size(); ++i) {
    EXPECT_EQ(a.landmarks[i].id, b.landmarks[i].id);
    EXPECT_EQ(a.landmarks[i].coordinates, b.landmarks[i].coordinates);
    EXPECT_EQ(a.landmarks[i].description, b.landmarks[i].description);
  }
  ASSERT_EQ(a.extension.has_value(), b.extension.has_value());
  if (!a.extension) return;
  const ModelExtension& x = *a.extension;
  const ModelExtension& y = *b.extension;
  EXPECT_EQ(x.version_major, y.version_major);
  EXPECT_EQ(x.version_minor, y.version_minor);
  EXPECT_EQ(x.vertex_segments, y.vertex_segments);
  EXPECT_EQ(x.teeth.upper_teeth_vertices, y.teeth.upper_teeth_vertices);
  EXPECT_EQ(x.teeth.lower_teeth_vertices, y.teeth.lower_teeth_vertices);
  EXPECT_EQ(x.teeth.chin_vertex, y.teeth.chin_vertex);
  EXPECT_EQ(x.teeth.lower_teeth_offset_from_chin_mm, y.teeth.lower_teeth_offset_from_chin_mm);
  EXPECT_EQ(x.ibug68_vertices, y.ibug68_vertices);
  ASSERT_EQ(x.expression_examples.size(), y.expression_examples.size());
  for (size_t e = 0; e < x.expression_examples.size(); ++e) {
    EXPECT_EQ(x.expression_examples[e].label, y.expression_examples[e].label);
    EXPECT_EQ(x.expression_examples[e].coefficients, y.expression_examples[e].coefficients);
  }
  ASSERT_EQ(x.identity_examples.size(), y.identity_examples.size());
  for (size_t i = 0; i < x.identity_examples.size(); ++i) {
    EXPECT_EQ(x.identity_examples[i].label, y.identity_examples[i].label);
    EXPECT_EQ(x.identity_examples[i].shape_coefficients, y.identity_examples[i].shape_coefficients);
    EXPECT_EQ(x.identity_examples[i].color_coefficients, y.identity_examples[i].color_coefficients);
  }
  EXPECT_EQ(x.shape_stddev, y.shape_stddev);
  EXPECT_EQ(x.color_stddev, y.color_stddev);
  EXPECT_EQ(x.expression_stddev, y.expression_stddev);
  EXPECT_EQ(x.reference_h_phi, y.reference_h_phi);
  EXPECT_EQ(x.provenance.toolkit_version, y.provenance.toolkit_version);
  EXPECT_EQ(x.provenance.git_commit, y.provenance.git_commit);
  EXPECT_EQ(x.provenance.build_time, y.provenance.build_time);
  EXPECT_EQ(x.provenance.options_json, y.provenance.options_json);
  ASSERT_EQ(x.provenance.inputs.size(), y.provenance.inputs.size());
  for (size_t i = 0; i < x.provenance.inputs.size(); ++i) {
    EXPECT_EQ(x.provenance.inputs[i].path, y.provenance.inputs[i].path);
    EXPECT_EQ(x.provenance.inputs[i].sha256, y.provenance.inputs[i].sha256);
  }
}

constexpr int kGridW = 6, kGridH = 5;  // 30 vertices, 40 triangles

// A block with an orthonormal basis from the QR decomposition of a random matrix.
PcaBlock MakeBlock(std::mt19937* rng, int k, const Eigen::VectorXf& mean, const std::string& representer) {
  std::normal_distribution<float> normal(0.0f, 1.0f);
  const Eigen::Index rows = mean.size();
  Eigen::MatrixXf random(rows, k);
  for (Eigen::Index i = 0; i < random.size(); ++i) random.data()[i] = normal(*rng);
  Eigen::HouseholderQR<Eigen::MatrixXf> qr(random);
  PcaBlock b;
  b.mean = mean;
  b.basis = qr.householderQ() * Eigen::MatrixXf::Identity(rows, k);
  b.variance.resize(k);
  for (int i = 0; i < k; ++i) b.variance[i] = 16.0f / static_cast<float>((i + 1) * (i + 1));
  b.noise_variance = 0.01f;
  b.build_time = "2026-12-13T08:00:00Z";
  b.representer_name = representer;
  b.points.resize(3, kGridW * kGridH);
  b.cells.resize(3, 2 * (kGridW - 1) * (kGridH - 1));
  int t = 0;
  for (int y = 0; y < kGridH; ++y) {
    for (int x = 0; x < kGridW; ++x) {
      b.points.col(y * kGridW + x) = Eigen::Vector3f(10.0f * x - 25.0f, 10.0f * y - 20.0f, 80.0f - 0.5f * x * x);
      if (x + 1 < kGridW && y + 1 < kGridH) {
        const int v = y * kGridW + x;
        b.cells.col(t++) = Eigen::Vector3i(v, v + 1, v + kGridW);
        b.cells.col(t++) = Eigen::Vector3i(v + 1, v + kGridW + 1, v + kGridW);
      }
    }
  }
  return b;
}

// A complete model of our own: 30 vertices, 4 shape, 3 color, 5 expression components, every extension item.
ModelFile MakeModel(bool with_expression = true) {
  std::mt19937 rng(20261213);
  std::uniform_real_distribution<float> unit(0.0f, 1.0f);
  const int n = kGridW * kGridH;
  ModelFile m;
  Eigen::VectorXf shape_mean(3 * n), color_mean(3 * n), expression_mean(3 * n);
  for (int i = 0; i < 3 * n; ++i) {
    color_mean[i] = unit(rng);
    expression_mean[i] = 0.1f * (unit(rng) - 0.5f);
  }
  m.shape = MakeBlock(&rng, 4, shape_mean, "gravis::MeshShapeRepresenter");
  for (int v = 0; v < n; ++v) m.shape.mean.segment<3>(3 * v) = m.shape.points.col(v);
  m.color = MakeBlock(&rng, 3, color_mean, "gravis::MeshColorRepresenter");
  if (with_expression) m.expression = MakeBlock(&rng, 5, expression_mean, "gravis::MeshExpressionRepresenter");
  m.landmarks = {{"nose.tip", Eigen::Vector3f(0.5f, 1.25f, 79.0f), "tip of the nose"},
                 {"eye.left.outer", Eigen::Vector3f(-20.0f, 10.0f, 70.125f), ""},
                 {"chin", Eigen::Vector3f(0.0f, -20.0f, 75.0f), "lowest point"}};

  ModelExtension ext;
  // Vertex ranges per segment: 0-19 skin, 20-21 lips, 22-23 mouth interior, 24-25 upper teeth,
  // 26-27 lower teeth, 28-29 eyes.
  for (int v = 0; v < n; ++v) {
    ext.vertex_segments.push_back(static_cast<std::uint8_t>(v < 20 ? 0 : (v - 20) / 2 + 1));
  }
  ext.teeth.upper_teeth_vertices = {24, 25};
  ext.teeth.lower_teeth_vertices = {27, 26};
  ext.teeth.chin_vertex = 2;
  ext.teeth.lower_teeth_offset_from_chin_mm = Eigen::Vector3f(1.5f, 12.0f, -8.25f);
  for (int i = 0; i < 68; ++i) ext.ibug68_vertices.push_back(i % 3 == 0 ? -1 : i % n);
  const int ke = with_expression ? 5 : 0;
  if (with_expression) {
    for (const char* label : {"aa", "PP", "open-3"}) {
      ExpressionExample example;
      example.label = label;
      example.coefficients.resize(ke);
      for (int i = 0; i < ke; ++i) example.coefficients[i] = 4.0f * unit(rng) - 2.0f;
      ext.expression_examples.push_back(example);
    }
  }
  for (const char* label : {"id-000", "id-001"}) {  // extension 1.1
    IdentityExample example;
    example.label = label;
    example.shape_coefficients.resize(4);
    example.color_coefficients.resize(3);
    for (int i = 0; i < 4; ++i) example.shape_coefficients[i] = 4.0f * unit(rng) - 2.0f;
    for (int i = 0; i < 3; ++i) example.color_coefficients[i] = 4.0f * unit(rng) - 2.0f;
    ext.identity_examples.push_back(example);
  }
  ext.shape_stddev = StandardDeviations(m.shape);
  ext.color_stddev = StandardDeviations(m.color);
  if (with_expression) ext.expression_stddev = StandardDeviations(*m.expression);
  ext.reference_h_phi.resize(2, n);
  for (int v = 0; v < n; ++v) {
    const Eigen::Vector3f p = m.shape.points.col(v);
    ext.reference_h_phi.col(v) = Eigen::Vector2f(p.y(), std::atan2(p.x(), p.z()));
  }
  ext.provenance.toolkit_version = "0.1.0";
  ext.provenance.git_commit = "0123456789abcdef0123456789abcdef01234567";
  ext.provenance.build_time = "2026-12-13T08:15:30Z";
  ext.provenance.options_json = R"({"components": {"shape": 4}, "smooth": true})";
  ext.provenance.inputs = {{"scans/aa.exr", Sha256Hex("aa scan")}, {"scans/PP.exr", Sha256Hex("PP scan")}};
  m.extension = ext;
  return m;
}

// ------------------------------------------------------------------------------------------ helpers

std::string Fixture() { return testing::SamplePath("random-momo.h5"); }

std::string CopyTo(const std::string& from, const std::string& name) {
  const std::string to = testing::TempDir("model") + "/" + name;
  fs::copy_file(from, to, fs::copy_options::overwrite_existing);
  fs::permissions(to, fs::perms::owner_read | fs::perms::owner_write);
  return to;
}

std::string WriteOwnModel(const std::string& name, const ModelFile& model = MakeModel()) {
  const std::string path = testing::TempDir("model-own") + "/" + name;
  WriteModelFile(model, path);
  return path;
}

// Edits one file in place.
void Edit(const std::string& path, const std::function<void(h5::File&)>& edit) {
  h5::File file = h5::File::OpenReadWrite(path);
  edit(file);
  file.Close();
}

void ReplaceFloat32(h5::File& f, const std::string& path, const std::vector<float>& values,
                    const std::vector<std::int64_t>& dims) {
  f.Delete(path);
  f.WriteFloat32(path, values.data(), dims);
}

void ReplaceInt32Scalar(h5::File& f, const std::string& path, std::int32_t value) {
  f.Delete(path);
  f.WriteInt32Scalar(path, value);
}

std::vector<float> RowMajor(const Eigen::MatrixXf& m) {
  const Eigen::Matrix<float, Eigen::Dynamic, Eigen::Dynamic, Eigen::RowMajor> r = m;
  return std::vector<float>(r.data(), r.data() + r.size());
}

// Expects ReadModelFile to fail with one line "FILE: ITEM: expected ..., found ..." naming `item`.
void ExpectRejected(const std::string& path, const std::string& item, const std::vector<std::string>& also = {}) {
  try {
    (void)ReadModelFile(path);
    ADD_FAILURE() << path << " was accepted; expected an error about " << item;
  } catch (const FormatError& e) {
    const std::string what = e.what();
    EXPECT_EQ(what.rfind(path + ": ", 0), 0u) << what;
    EXPECT_NE(what.find(item), std::string::npos) << "message does not name " << item << ": " << what;
    EXPECT_NE(what.find(": expected "), std::string::npos) << what;
    EXPECT_NE(what.find(", found "), std::string::npos) << what;
    EXPECT_EQ(what.find('\n'), std::string::npos) << what;
    for (const std::string& s : also) EXPECT_NE(what.find(s), std::string::npos) << "no '" << s << "' in: " << what;
  }
  // The validator agrees with the reader.
  EXPECT_THROW(ValidateModelFile(path), FormatError);
}

// ------------------------------------------------------------------------------------------ the fixture

TEST(ModelFixture, SampleIsTheSharedFixtureUnchanged) {
  const std::string shared = testing::SharedPath("fixtures/momo/random-momo.h5");
  if (!fs::exists(shared)) GTEST_SKIP() << "no shared fixture next to the checkout (" << shared << ")";
  EXPECT_EQ(Sha256FileHex(Fixture()), Sha256FileHex(shared));
}

TEST(ModelFixture, ReaderReturnsTheNumbersH5dumpPrints) {
  SKIP_WITHOUT_H5DUMP();
  const ModelFile model = ReadModelFile(Fixture());
  ExpectMatchesH5dump(Fixture(), model);
  // Known from the fixture's description (its README): 25 vertices, 32 triangles, 10 components per block.
  EXPECT_EQ(model.shape.num_vertices(), 25);
  EXPECT_EQ(model.shape.cells.cols(), 32);
  EXPECT_EQ(model.shape.num_components(), 10);
  EXPECT_EQ(model.color.num_components(), 10);
  ASSERT_TRUE(model.expression.has_value());
  EXPECT_EQ(model.expression->num_components(), 10);
  EXPECT_EQ(model.landmarks.size(), 5u);
  EXPECT_FALSE(model.extension.has_value());
}

TEST(ModelFixture, DialectIsScalismo) {
  const ModelFile model = ReadModelFile(Fixture());
  EXPECT_EQ(model.dialect.rfind("scalismo", 0), 0u) << model.dialect;
  EXPECT_NE(model.dialect.find("int32 cells"), std::string::npos) << model.dialect;
  EXPECT_NE(model.dialect.find("statismo 0.9"), std::string::npos) << model.dialect;
  EXPECT_NE(model.dialect.find("no extension"), std::string::npos) << model.dialect;
}

TEST(ModelFixture, OurWriterReproducesItAndItsLayout) {
  SKIP_WITHOUT_H5DUMP();
  const ModelFile original = ReadModelFile(Fixture());
  const std::string path = testing::TempDir("model-fixture-rw") + "/rewritten.h5";
  WriteModelFile(original, path);
  const ModelFile again = ReadModelFile(path);
  ExpectModelsEqual(original, again);
  ExpectMatchesH5dump(path, again);
  EXPECT_EQ(again.dialect, original.dialect);
  // Every dataset the Basel writer made exists in ours with the same class and dataspace, so Basel
  // readers find what they look for.
  const h5::File fixture = h5::File::OpenRead(Fixture());
  const h5::File ours = h5::File::OpenRead(path);
  std::function<void(const std::string&)> walk = [&](const std::string& group) {
    for (const std::string& child : fixture.Children(group)) {
      const std::string p = (group == "/" ? "" : group) + "/" + child;
      ASSERT_TRUE(ours.Exists(p)) << p;
      if (fixture.IsGroup(p)) {
        EXPECT_TRUE(ours.IsGroup(p)) << p;
        walk(p);
        continue;
      }
      const std::string theirs_type = DumpDatatype(Fixture(), p);
      const std::string our_type = DumpDatatype(path, p);
      EXPECT_EQ(our_type, theirs_type) << p;
      EXPECT_EQ(DumpDataspace(path, p), DumpDataspace(Fixture(), p)) << p;
    }
  };
  walk("/");
  for (const char* g : {"/shape/representer", "/color/representer", "/expression/representer"}) {
    EXPECT_EQ(DumpStringAttribute(path, std::string(g) + "/datasetType"),
              DumpStringAttribute(Fixture(), std::string(g) + "/datasetType"));
  }
  EXPECT_EQ(DumpString(path, "/color/representer/colorspace"), "RGB");
}

// ------------------------------------------------------------------------------------------ our files

TEST(ModelOwn, ConstructionIsValid) {
  const ModelFile m = MakeModel();
  EXPECT_NO_THROW(CheckModel(m, "memory"));
  // The QR basis is orthonormal by construction.
  const Eigen::MatrixXf gram = m.shape.basis.transpose() * m.shape.basis;
  EXPECT_LT((gram - Eigen::MatrixXf::Identity(4, 4)).cwiseAbs().maxCoeff(), 1e-5f);
}

TEST(ModelOwn, LoadsBackIdentically) {
  const ModelFile m = MakeModel();
  const std::string path = WriteOwnModel("own.h5", m);
  const ModelFile again = ReadModelFile(path);
  ExpectModelsEqual(m, again);
  EXPECT_EQ(again.dialect.rfind("scalismo", 0), 0u) << again.dialect;
  EXPECT_NE(again.dialect.find("mm-reanimate-model 1." + std::to_string(kModelExtensionMinor)), std::string::npos)
      << again.dialect;
  EXPECT_NO_THROW(ValidateModelFile(path));
}

TEST(ModelOwn, PassesTheSameH5dumpChecksAsTheFixture) {
  SKIP_WITHOUT_H5DUMP();
  const ModelFile m = MakeModel();
  const std::string path = WriteOwnModel("own-dump.h5", m);
  ExpectMatchesH5dump(path, m);
  // The scalismo dialect, as h5dump sees it.
  EXPECT_EQ(DumpDatatype(path, "/shape/representer/cells"), "H5T_STD_I32LE");
  EXPECT_EQ(DumpDataspace(path, "/shape/model/noiseVariance"), "SIMPLE { ( 1 ) / ( 1 ) }");
  EXPECT_EQ(DumpDataspace(path, "/shape/modelinfo/build-time"), "SIMPLE { ( 1 ) / ( 1 ) }");
  EXPECT_EQ(DumpDataspace(path, "/shape/modelinfo/scores"), "SIMPLE { ( 1, 1 ) / ( 1, 1 ) }");
  EXPECT_EQ(DumpString(path, "/catalog/MorphableModel.expression/modelType"), "POLYGON_MESH_DATA_MODEL");
  EXPECT_EQ(DumpString(path, "/catalog/MorphableModel.shape/modelType"), "POLYGON_MESH_MODEL");
  EXPECT_EQ(DumpString(path, "/catalog/MorphableModel/modelType"), "CUSTOM_MODEL");
}

TEST(ModelOwn, WithoutExpressionBlock) {
  const ModelFile m = MakeModel(/*with_expression=*/false);
  const std::string path = WriteOwnModel("no-expression.h5", m);
  const ModelFile again = ReadModelFile(path);
  EXPECT_FALSE(again.expression.has_value());
  ExpectModelsEqual(m, again);
}

TEST(ModelOwn, WithoutExtensionIsAPlainBaselFile) {
  ModelFile m = MakeModel();
  m.extension.reset();
  const std::string path = WriteOwnModel("plain.h5", m);
  EXPECT_FALSE(h5::File::OpenRead(path).Exists("/reanimate"));
  ExpectModelsEqual(m, ReadModelFile(path));
}

TEST(ModelOwn, ProvenanceHashesInputs) {
  const std::string dir = testing::TempDir("model-prov");
  std::ofstream(dir + "/scan.bin") << "abc";
  const Provenance p = MakeProvenance({dir + "/scan.bin"}, R"({"a": 1})", "");
  ASSERT_EQ(p.inputs.size(), 1u);
  // FIPS 180-4 example value for "abc".
  EXPECT_EQ(p.inputs[0].sha256, "ba7816bf8f01cfea414140de5dae2223b00361a396177a9cb410ff61f20015ad");
  EXPECT_EQ(p.git_commit, "unknown");
  EXPECT_EQ(p.toolkit_version, MM_TOOLKIT_VERSION);
  ModelFile m = MakeModel();
  m.extension->provenance = p;
  EXPECT_NO_THROW(CheckModel(m, "memory"));  // the build time is ISO 8601 UTC
  EXPECT_THROW(MakeProvenance({dir + "/missing.bin"}, "{}", "x"), FormatError);
}

// Two builds of the same inputs gave different bytes (the build time, HDF5's object times). With
// SOURCE_DATE_EPOCH set, the provenance takes that time and the files are identical byte for byte.
TEST(ModelOwn, SourceDateEpochMakesTheFileReproducible) {
  const std::string dir = testing::TempDir("model-reproducible");
  std::ofstream(dir + "/scan.bin") << "abc";
  ::setenv("SOURCE_DATE_EPOCH", "1700000000", 1);
  std::string bytes[2];
  for (int k = 0; k < 2; ++k) {
    ModelFile m = MakeModel();
    m.extension->provenance = MakeProvenance({dir + "/scan.bin"}, R"({"a": 1})", "abc123");
    EXPECT_EQ(m.extension->provenance.build_time, "2023-11-14T22:13:20Z");
    WriteModelFile(m, dir + "/model-" + std::to_string(k) + ".h5");
    bytes[k] = ReadFileBytes(dir + "/model-" + std::to_string(k) + ".h5");
    if (k == 0) std::this_thread::sleep_for(std::chrono::milliseconds(1100));  // another second on the clock
  }
  EXPECT_EQ(bytes[0], bytes[1]);
  ::setenv("SOURCE_DATE_EPOCH", "yesterday", 1);
  EXPECT_THROW(MakeProvenance({dir + "/scan.bin"}, "{}", ""), OptionsError);
  ::unsetenv("SOURCE_DATE_EPOCH");
  EXPECT_NE(MakeProvenance({dir + "/scan.bin"}, "{}", "").build_time, "2023-11-14T22:13:20Z");
}

TEST(ModelOwn, SummaryReportsTheConstruction) {
  const nlohmann::json s = SummarizeModel(ReadModelFile(WriteOwnModel("summary.h5")));
  EXPECT_EQ(s["vertices"], kGridW * kGridH);
  EXPECT_EQ(s["triangles"], 2 * (kGridW - 1) * (kGridH - 1));
  EXPECT_EQ(s["shape"]["components"], 4);
  EXPECT_EQ(s["color"]["components"], 3);
  EXPECT_EQ(s["expression"]["components"], 5);
  EXPECT_EQ(s["landmarks"], 3);
  EXPECT_EQ(s["extension"]["version"], "1." + std::to_string(kModelExtensionMinor));
  EXPECT_EQ(s["extension"]["identity_examples"], 2);
  EXPECT_EQ(s["extension"]["expression_examples"], 3);
  EXPECT_EQ(s["extension"]["expression_labels"], nlohmann::json({"aa", "PP", "open-3"}));
  EXPECT_EQ(s["extension"]["segment_vertices"]["skin"], 20);
  EXPECT_EQ(s["extension"]["segment_vertices"]["eyes"], 2);
  EXPECT_EQ(s["extension"]["ibug68_on_mesh"], 68 - 23);  // every third of 68 is -1
  EXPECT_EQ(s["extension"]["upper_teeth_vertices"], 2);
  EXPECT_NE(s["dialect"].get<std::string>().find("scalismo"), std::string::npos);
  EXPECT_TRUE(SummarizeModel(ReadModelFile(Fixture()))["extension"].is_null());
}

// ------------------------------------------------------------------------------------------ writer

TEST(ModelWriter, RefusesAnInvalidModelAndLeavesTheTargetAlone) {
  const std::string dir = testing::TempDir("model-refuse");
  const std::string target = dir + "/model.h5";
  ModelFile m = MakeModel();
  WriteModelFile(m, target);
  const std::string before = Sha256FileHex(target);
  m.shape.mean[7] = NAN;
  try {
    WriteModelFile(m, target);
    ADD_FAILURE() << "a NaN mean was written";
  } catch (const FormatError& e) {
    EXPECT_NE(std::string(e.what()).find("/shape/model/mean[7]"), std::string::npos) << e.what();
  }
  EXPECT_EQ(Sha256FileHex(target), before);
  m = MakeModel();
  m.extension->shape_stddev[1] *= 1.5f;
  EXPECT_THROW(WriteModelFile(m, dir + "/other.h5"), FormatError);
  EXPECT_FALSE(fs::exists(dir + "/other.h5"));
  m = MakeModel();
  m.extension->teeth.upper_teeth_vertices = {24, 3};  // vertex 3 is skin
  EXPECT_THROW(WriteModelFile(m, dir + "/other.h5"), FormatError);
  m = MakeModel();
  m.extension->provenance.inputs[0].sha256 = "not a hash";
  EXPECT_THROW(WriteModelFile(m, dir + "/other.h5"), FormatError);
  m = MakeModel();
  m.color.mean.conservativeResize(m.color.mean.size() - 3);  // one vertex fewer than the shape
  EXPECT_THROW(WriteModelFile(m, dir + "/other.h5"), FormatError);
  // No temporary file is left behind.
  int entries = 0;
  for (const auto& entry : fs::directory_iterator(dir)) {
    (void)entry;
    ++entries;
  }
  EXPECT_EQ(entries, 1);
}

// ------------------------------------------------------------------------------------------ dialects

// The fixture with every string as a C++ statismo writer stores it: fixed length on a scalar dataspace.
void MakeStringsScalar(h5::File& f, const std::string& source) {
  const h5::File original = h5::File::OpenRead(source);
  std::function<void(const std::string&)> walk = [&](const std::string& group) {
    for (const std::string& child : original.Children(group)) {
      const std::string p = (group == "/" ? "" : group) + "/" + child;
      if (original.IsGroup(p)) {
        walk(p);
      } else if (original.Info(p).dtype == h5::DType::kString) {
        const std::string value = original.ReadString(p);
        f.Delete(p);
        f.WriteString(p, value, /*one_element_array=*/false);
      }
    }
  };
  walk("/");
  for (const char* g : {"/shape/representer", "/color/representer", "/expression/representer"}) {
    for (const char* name : {"name", "datasetType"}) {
      const std::string value = original.ReadStringAttribute(g, name);
      f.DeleteAttribute(g, name);
      f.WriteStringAttribute(g, name, value, /*one_element_array=*/false);
    }
  }
}

void MakeCellsUInt32(h5::File& f, const ModelFile& m) {
  for (const auto& [g, block] : {std::pair<std::string, const PcaBlock*>{"/shape", &m.shape},
                                 {"/color", &m.color},
                                 {"/expression", &*m.expression}}) {
    const Eigen::Matrix<std::uint32_t, 3, Eigen::Dynamic, Eigen::RowMajor> cells = block->cells.cast<std::uint32_t>();
    f.Delete(g + "/representer/cells");
    f.WriteUInt32(g + "/representer/cells", cells.data(), {3, cells.cols()});
  }
}

void MakeNoiseScalar(h5::File& f, const ModelFile& m) {
  for (const auto& [g, block] : {std::pair<std::string, const PcaBlock*>{"/shape", &m.shape},
                                 {"/color", &m.color},
                                 {"/expression", &*m.expression}}) {
    ReplaceFloat32(f, g + "/model/noiseVariance", {block->noise_variance}, {});
  }
}

// statismo 0.8 stores U * sqrt(lambda).
void ScaleBasesLikeVersion08(h5::File& f, const ModelFile& m) {
  for (const auto& [g, block] : {std::pair<std::string, const PcaBlock*>{"/shape", &m.shape},
                                 {"/color", &m.color},
                                 {"/expression", &*m.expression}}) {
    const Eigen::MatrixXf scaled = block->basis * block->variance.cwiseSqrt().asDiagonal();
    ReplaceFloat32(f, g + "/model/pcaBasis", RowMajor(scaled), {scaled.rows(), scaled.cols()});
  }
}

void ExpectBasesClose(const ModelFile& read, const ModelFile& original) {
  for (const auto& [a, b] : {std::pair<const PcaBlock*, const PcaBlock*>{&read.shape, &original.shape},
                             {&read.color, &original.color},
                             {&*read.expression, &*original.expression}}) {
    ASSERT_EQ(a->basis.rows(), b->basis.rows());
    ASSERT_EQ(a->basis.cols(), b->basis.cols());
    EXPECT_LT((a->basis - b->basis).cwiseAbs().maxCoeff(), 1e-6f);
    const Eigen::MatrixXf gram = a->basis.transpose() * a->basis;
    EXPECT_LT((gram - Eigen::MatrixXf::Identity(gram.rows(), gram.cols())).cwiseAbs().maxCoeff(), 1e-5f);
    EXPECT_EQ(a->variance, b->variance);
    EXPECT_EQ(a->mean, b->mean);
  }
}

TEST(ModelDialect, UInt32Cells) {
  const ModelFile original = ReadModelFile(Fixture());
  const std::string path = CopyTo(Fixture(), "uint32-cells.h5");
  Edit(path, [&](h5::File& f) { MakeCellsUInt32(f, original); });
  ASSERT_EQ(h5::File::OpenRead(path).Info("/shape/representer/cells").dtype, h5::DType::kUInt32);
  const ModelFile m = ReadModelFile(path);
  ExpectModelsEqual(original, m);
  EXPECT_NE(m.dialect.find("uint32 cells"), std::string::npos) << m.dialect;
}

TEST(ModelDialect, ScalarStrings) {
  const ModelFile original = ReadModelFile(Fixture());
  const std::string path = CopyTo(Fixture(), "scalar-strings.h5");
  Edit(path, [&](h5::File& f) { MakeStringsScalar(f, Fixture()); });
  ASSERT_TRUE(h5::File::OpenRead(path).Info("/metadata/landmarks/json").scalar);
  const ModelFile m = ReadModelFile(path);
  ExpectModelsEqual(original, m);
  EXPECT_NE(m.dialect.find("scalar strings"), std::string::npos) << m.dialect;
}

TEST(ModelDialect, ScalarNoiseVariance) {
  const ModelFile original = ReadModelFile(Fixture());
  const std::string path = CopyTo(Fixture(), "scalar-noise.h5");
  Edit(path, [&](h5::File& f) { MakeNoiseScalar(f, original); });
  ASSERT_TRUE(h5::File::OpenRead(path).Info("/shape/model/noiseVariance").scalar);
  const ModelFile m = ReadModelFile(path);
  ExpectModelsEqual(original, m);
  EXPECT_NE(m.dialect.find("scalar noiseVariance"), std::string::npos) << m.dialect;
}

TEST(ModelDialect, StatismoCxxFile) {
  const ModelFile original = ReadModelFile(Fixture());
  const std::string path = CopyTo(Fixture(), "statismo-cxx.h5");
  Edit(path, [&](h5::File& f) {
    MakeCellsUInt32(f, original);
    MakeStringsScalar(f, Fixture());
    MakeNoiseScalar(f, original);
    const float mm = 0.001f;
    f.WriteFloat32("/shape/representer/length-unit", &mm, {});
  });
  const ModelFile m = ReadModelFile(path);
  ExpectModelsEqual(original, m);
  EXPECT_EQ(m.dialect.rfind("statismo C++", 0), 0u) << m.dialect;
}

TEST(ModelDialect, Version08BasisIsDividedBySqrtVariance) {
  const ModelFile original = ReadModelFile(Fixture());
  const std::string path = CopyTo(Fixture(), "v08.h5");
  Edit(path, [&](h5::File& f) {
    ScaleBasesLikeVersion08(f, original);
    for (const char* g : {"", "/shape", "/color", "/expression"}) {
      ReplaceInt32Scalar(f, std::string(g) + "/version/minorVersion", 8);
    }
  });
  const ModelFile m = ReadModelFile(path);
  ExpectBasesClose(m, original);
  EXPECT_EQ(m.version_minor, 8);
  EXPECT_EQ(m.shape.version_minor, 8);
  EXPECT_NE(m.dialect.find("statismo 0.8"), std::string::npos) << m.dialect;
  EXPECT_NE(m.dialect.find("divided by sqrt(variance)"), std::string::npos) << m.dialect;
  // Written back, it is an ordinary 0.9 file with the orthonormal basis.
  const std::string rewritten = testing::TempDir("model-v08-rw") + "/v09.h5";
  WriteModelFile(m, rewritten);
  const ModelFile again = ReadModelFile(rewritten);
  EXPECT_EQ(again.version_minor, 9);
  EXPECT_EQ(again.shape.basis, m.shape.basis);
}

TEST(ModelDialect, NoVersionIsReadAsVersion08) {
  const ModelFile original = ReadModelFile(Fixture());
  const std::string path = CopyTo(Fixture(), "no-version.h5");
  Edit(path, [&](h5::File& f) {
    ScaleBasesLikeVersion08(f, original);
    for (const char* g : {"/version", "/shape/version", "/color/version", "/expression/version"}) f.Delete(g);
  });
  const ModelFile m = ReadModelFile(path);
  ExpectBasesClose(m, original);
  EXPECT_EQ(m.version_major, 0);
  EXPECT_EQ(m.version_minor, 8);
  EXPECT_NE(m.dialect.find("no /version"), std::string::npos) << m.dialect;
}

TEST(ModelDialect, LegacyReferenceMeshRepresenter) {
  const ModelFile original = ReadModelFile(Fixture());
  const std::string path = CopyTo(Fixture(), "legacy-representer.h5");
  Edit(path, [&](h5::File& f) {
    for (const auto& [g, block] : {std::pair<std::string, const PcaBlock*>{"/shape", &original.shape},
                                   {"/color", &original.color},
                                   {"/expression", &*original.expression}}) {
      f.Delete(g + "/representer/points");
      f.Delete(g + "/representer/cells");
      // [N, 3] and [T, 3]: vertex i, triangle t are rows.
      const Eigen::Matrix<float, Eigen::Dynamic, 3, Eigen::RowMajor> vertices = block->points.transpose();
      f.WriteFloat32(g + "/representer/reference-mesh/vertex-coordinates", vertices.data(), {vertices.rows(), 3});
      const Eigen::Matrix<std::uint32_t, Eigen::Dynamic, 3, Eigen::RowMajor> triangles =
          block->cells.transpose().cast<std::uint32_t>();
      f.WriteUInt32(g + "/representer/reference-mesh/triangle-list", triangles.data(), {triangles.rows(), 3});
    }
    f.DeleteAttribute("/shape/representer", "name");
    f.WriteStringAttribute("/shape/representer", "name", "gravis::Mesh Shape Representer");
  });
  const ModelFile m = ReadModelFile(path);
  EXPECT_EQ(m.shape.points, original.shape.points);
  EXPECT_EQ(m.shape.cells, original.shape.cells);
  EXPECT_EQ(m.expression->cells, original.expression->cells);
  EXPECT_EQ(m.shape.representer_name, "gravis::Mesh Shape Representer");
  EXPECT_NE(m.dialect.find("legacy reference-mesh representer"), std::string::npos) << m.dialect;
}

TEST(ModelDialect, OlderLandmarkText) {
  const std::string path = CopyTo(Fixture(), "landmark-text.h5");
  Edit(path, [](h5::File& f) {
    f.Delete("/metadata/landmarks/json");
    f.WriteString("/metadata/landmarks/text", "nose 1 0.5 1.25 79\nchin 0 0 -20 75\n", false);
  });
  const ModelFile m = ReadModelFile(path);
  ASSERT_EQ(m.landmarks.size(), 2u);
  EXPECT_EQ(m.landmarks[0].id, "nose");
  EXPECT_EQ(m.landmarks[1].coordinates, Eigen::Vector3f(0.0f, -20.0f, 75.0f));
}

// ------------------------------------------------------------------------------------------ bad input

TEST(ModelBadInput, EmptyFileDirectoryMissingRandomBytesTruncated) {
  const std::string dir = testing::TempDir("model-bad");
  std::ofstream(dir + "/empty.h5").close();
  ExpectRejected(dir + "/empty.h5", "file", {"empty"});
  fs::create_directories(dir + "/folder.h5");
  ExpectRejected(dir + "/folder.h5", "file", {"directory"});
  ExpectRejected(dir + "/missing.h5", "file");
  {
    std::mt19937 rng(7);
    std::ofstream out(dir + "/random.h5", std::ios::binary);
    for (int i = 0; i < 5000; ++i) out.put(static_cast<char>(rng() & 0xff));
  }
  ExpectRejected(dir + "/random.h5", "signature");
  const std::string good = WriteOwnModel("to-truncate.h5");
  for (const double fraction : {0.5, 0.95}) {
    const std::string bytes = ReadFileBytes(good);
    const std::string truncated = dir + "/truncated.h5";
    std::ofstream(truncated, std::ios::binary) << bytes.substr(0, static_cast<size_t>(bytes.size() * fraction));
    ExpectRejected(truncated, "file", {"truncated"});
  }
}

TEST(ModelBadInput, HdfFileThatIsNoModel) {
  const std::string path = testing::TempDir("model-nomodel") + "/other.h5";
  {
    h5::File f = h5::File::Create(path, path);
    f.WriteInt32Scalar("/something", 1);
    f.Close();
  }
  ExpectRejected(path, "/shape", {"missing"});
}

TEST(ModelBadInput, NewerOrWrongStatismoVersion) {
  std::string path = CopyTo(Fixture(), "v2.h5");
  Edit(path, [](h5::File& f) { ReplaceInt32Scalar(f, "/version/majorVersion", 2); });
  ExpectRejected(path, "/version/majorVersion", {"found 2"});
  path = CopyTo(Fixture(), "block-v3.h5");
  Edit(path, [](h5::File& f) { ReplaceInt32Scalar(f, "/shape/version/majorVersion", 3); });
  ExpectRejected(path, "/shape/version/majorVersion", {"found 3"});
  path = CopyTo(Fixture(), "version-string.h5");
  Edit(path, [](h5::File& f) {
    f.Delete("/version/majorVersion");
    f.WriteString("/version/majorVersion", "0");
  });
  ExpectRejected(path, "/version/majorVersion", {"string"});
  path = CopyTo(Fixture(), "version-negative.h5");
  Edit(path, [](h5::File& f) { ReplaceInt32Scalar(f, "/version/minorVersion", -9); });
  ExpectRejected(path, "/version/minorVersion");
}

TEST(ModelBadInput, MissingDatasetsAndGroups) {
  for (const std::string item :
       {"/shape/model/pcaBasis", "/shape/model/mean", "/color/model/pcaVariance", "/expression/model/noiseVariance",
        "/color/representer/points", "/shape/representer/cells", "/color", "/shape"}) {
    const std::string path = CopyTo(Fixture(), "missing.h5");
    Edit(path, [&](h5::File& f) { f.Delete(item); });
    ExpectRejected(path, item, {"missing"});
  }
}

TEST(ModelBadInput, WrongShapes) {
  const ModelFile m = ReadModelFile(Fixture());
  std::string path = CopyTo(Fixture(), "basis-rows.h5");
  Edit(path, [&](h5::File& f) {
    const Eigen::MatrixXf fewer = m.shape.basis.topRows(m.shape.basis.rows() - 3);
    ReplaceFloat32(f, "/shape/model/pcaBasis", RowMajor(fewer), {fewer.rows(), fewer.cols()});
  });
  ExpectRejected(path, "/shape/model/pcaBasis", {"[72, 10]"});
  path = CopyTo(Fixture(), "mean-not-3n.h5");
  Edit(path, [&](h5::File& f) {
    std::vector<float> mean(m.shape.mean.data(), m.shape.mean.data() + m.shape.mean.size());
    mean.push_back(1.0f);
    ReplaceFloat32(f, "/shape/model/mean", mean, {static_cast<std::int64_t>(mean.size())});
  });
  ExpectRejected(path, "/shape/model/mean", {"[76]"});
  path = CopyTo(Fixture(), "variance-2d.h5");
  Edit(path, [&](h5::File& f) {
    ReplaceFloat32(f, "/color/model/pcaVariance",
                   std::vector<float>(m.color.variance.data(), m.color.variance.data() + 10), {10, 1});
  });
  ExpectRejected(path, "/color/model/pcaVariance", {"[10, 1]"});
  path = CopyTo(Fixture(), "color-n.h5");  // the color block has 24 vertices, the shape 25
  Edit(path, [&](h5::File& f) { ReplaceFloat32(f, "/color/model/mean", std::vector<float>(72, 0.5f), {72}); });
  ExpectRejected(path, "/color/model/mean", {"N=25"});
  path = CopyTo(Fixture(), "cells-4.h5");
  Edit(path, [&](h5::File& f) {
    f.Delete("/shape/representer/cells");
    const std::vector<std::int32_t> cells(4 * 32, 0);
    f.WriteInt32("/shape/representer/cells", cells.data(), {4, 32});
  });
  ExpectRejected(path, "/shape/representer/cells", {"[4, 32]"});
}

TEST(ModelBadInput, WrongDtypes) {
  const ModelFile m = ReadModelFile(Fixture());
  std::string path = CopyTo(Fixture(), "basis-f64.h5");
  Edit(path, [&](h5::File& f) {
    const Eigen::Matrix<double, Eigen::Dynamic, Eigen::Dynamic, Eigen::RowMajor> basis = m.shape.basis.cast<double>();
    f.Delete("/shape/model/pcaBasis");
    f.WriteFloat64("/shape/model/pcaBasis", basis.data(), {basis.rows(), basis.cols()});
  });
  ExpectRejected(path, "/shape/model/pcaBasis", {"float32", "float64"});
  path = CopyTo(Fixture(), "cells-float.h5");
  Edit(path, [&](h5::File& f) {
    const Eigen::Matrix<float, 3, Eigen::Dynamic, Eigen::RowMajor> cells = m.color.cells.cast<float>();
    ReplaceFloat32(f, "/color/representer/cells", std::vector<float>(cells.data(), cells.data() + cells.size()),
                   {3, cells.cols()});
  });
  ExpectRejected(path, "/color/representer/cells", {"int32 or uint32", "float32"});
  path = CopyTo(Fixture(), "json-number.h5");
  Edit(path, [](h5::File& f) {
    f.Delete("/metadata/landmarks/json");
    f.WriteInt32Scalar("/metadata/landmarks/json", 5);
  });
  ExpectRejected(path, "/metadata/landmarks/json", {"string"});
}

TEST(ModelBadInput, NanAndInfValues) {
  const ModelFile m = ReadModelFile(Fixture());
  std::string path = CopyTo(Fixture(), "nan-basis.h5");
  Edit(path, [&](h5::File& f) {
    std::vector<float> basis = RowMajor(m.shape.basis);
    basis[2 * 10 + 3] = NAN;  // row 2, column 3
    ReplaceFloat32(f, "/shape/model/pcaBasis", basis, {75, 10});
  });
  ExpectRejected(path, "/shape/model/pcaBasis[2, 3]", {"finite"});
  path = CopyTo(Fixture(), "inf-mean.h5");
  Edit(path, [&](h5::File& f) {
    std::vector<float> mean(m.color.mean.data(), m.color.mean.data() + 75);
    mean[40] = INFINITY;
    ReplaceFloat32(f, "/color/model/mean", mean, {75});
  });
  ExpectRejected(path, "/color/model/mean[40]", {"finite", "inf"});
  path = CopyTo(Fixture(), "nan-noise.h5");
  Edit(path, [](h5::File& f) { ReplaceFloat32(f, "/expression/model/noiseVariance", {NAN}, {1}); });
  ExpectRejected(path, "/expression/model/noiseVariance", {"finite"});
  path = CopyTo(Fixture(), "negative-variance.h5");
  Edit(path, [&](h5::File& f) {
    std::vector<float> variance(m.shape.variance.data(), m.shape.variance.data() + 10);
    variance[4] = -1.0f;
    ReplaceFloat32(f, "/shape/model/pcaVariance", variance, {10});
  });
  ExpectRejected(path, "/shape/model/pcaVariance[4]");
  path = WriteOwnModel("nan-hphi.h5");
  Edit(path, [&](h5::File& f) {
    std::vector<float> h_phi(60, 0.0f);
    h_phi[31] = NAN;
    ReplaceFloat32(f, "/reanimate/reference/hPhi", h_phi, {2, 30});
  });
  ExpectRejected(path, "/reanimate/reference/hPhi[31]", {"finite"});
}

TEST(ModelBadInput, SemanticErrors) {
  const ModelFile m = ReadModelFile(Fixture());
  std::string path = CopyTo(Fixture(), "cell-range.h5");
  Edit(path, [&](h5::File& f) {
    Eigen::Matrix<std::int32_t, 3, Eigen::Dynamic, Eigen::RowMajor> cells = m.expression->cells;
    cells(1, 5) = 25;
    f.Delete("/expression/representer/cells");
    f.WriteInt32("/expression/representer/cells", cells.data(), {3, cells.cols()});
  });
  ExpectRejected(path, "/expression/representer/cells[1, 5]", {"[0, 25)", "found 25"});
  path = CopyTo(Fixture(), "bad-json.h5");
  Edit(path, [](h5::File& f) {
    f.Delete("/metadata/landmarks/json");
    f.WriteString("/metadata/landmarks/json", R"([{"id": "a", "coordinates": [1, 2]}])");
  });
  ExpectRejected(path, "/metadata/landmarks/json[0].coordinates", {"3 numbers"});
  path = CopyTo(Fixture(), "broken-json.h5");
  Edit(path, [](h5::File& f) {
    f.Delete("/metadata/landmarks/json");
    f.WriteString("/metadata/landmarks/json", R"([{"id": "a", )");
  });
  ExpectRejected(path, "/metadata/landmarks/json", {"invalid JSON"});
  path = CopyTo(Fixture(), "not-orthonormal.h5");
  Edit(path, [&](h5::File& f) {
    const Eigen::MatrixXf doubled = 2.0f * m.color.basis;
    ReplaceFloat32(f, "/color/model/pcaBasis", RowMajor(doubled), {75, 10});
  });
  ExpectRejected(path, "/color/model/pcaBasis", {"orthonormal"});
  path = CopyTo(Fixture(), "v08-zero-variance.h5");
  Edit(path, [&](h5::File& f) {
    ReplaceInt32Scalar(f, "/shape/version/minorVersion", 8);
    std::vector<float> variance(m.shape.variance.data(), m.shape.variance.data() + 10);
    variance[6] = 0.0f;
    ReplaceFloat32(f, "/shape/model/pcaVariance", variance, {10});
  });
  ExpectRejected(path, "/shape/model/pcaVariance[6]", {"positive"});
}

TEST(ModelBadInput, ExtensionErrors) {
  const ModelFile m = MakeModel();
  std::string path = WriteOwnModel("ext-newer.h5");
  Edit(path, [](h5::File& f) {
    ReplaceInt32Scalar(f, "/reanimate/version/majorVersion", 2);
    f.Delete("/reanimate/teeth");  // a newer layout: the version message must come first
  });
  ExpectRejected(path, "/reanimate/version/majorVersion", {"newer", "found 2." + std::to_string(kModelExtensionMinor)});
  path = WriteOwnModel("ext-newer-minor.h5");
  Edit(path, [](h5::File& f) { ReplaceInt32Scalar(f, "/reanimate/version/minorVersion", 7); });
  EXPECT_EQ(ReadModelFile(path).extension->version_minor, 7);  // additive: accepted
  path = WriteOwnModel("ext-format.h5");
  Edit(path, [](h5::File& f) {
    f.DeleteAttribute("/reanimate", "format");
    f.WriteStringAttribute("/reanimate", "format", "someone-else");
  });
  ExpectRejected(path, "/reanimate@format", {"someone-else"});
  for (const std::string item : {"/reanimate/teeth/chinVertex", "/reanimate/stddev/expression",
                                 "/reanimate/provenance/inputs/sha256", "/reanimate/segments/names"}) {
    path = WriteOwnModel("ext-missing.h5");
    Edit(path, [&](h5::File& f) { f.Delete(item); });
    ExpectRejected(path, item, {"missing"});
  }
  path = WriteOwnModel("ext-stddev.h5");
  Edit(path, [&](h5::File& f) {
    std::vector<float> stddev(m.extension->shape_stddev.data(), m.extension->shape_stddev.data() + 4);
    stddev[2] = m.shape.variance[2];  // the variance, not its square root
    ReplaceFloat32(f, "/reanimate/stddev/shape", stddev, {4});
  });
  ExpectRejected(path, "/reanimate/stddev/shape[2]", {"sqrt(pcaVariance)"});
  path = WriteOwnModel("ext-segment.h5");
  Edit(path, [&](h5::File& f) {
    std::vector<std::uint8_t> segments = m.extension->vertex_segments;
    segments[11] = 6;
    f.Delete("/reanimate/segments/vertexSegment");
    f.WriteUInt8("/reanimate/segments/vertexSegment", segments.data(), {30});
  });
  ExpectRejected(path, "/reanimate/segments/vertexSegment[11]");
  path = WriteOwnModel("ext-segment-count.h5");
  Edit(path, [&](h5::File& f) {
    const std::vector<std::uint8_t> segments(29, 0);
    f.Delete("/reanimate/segments/vertexSegment");
    f.WriteUInt8("/reanimate/segments/vertexSegment", segments.data(), {29});
  });
  ExpectRejected(path, "/reanimate/segments/vertexSegment", {"N=30"});
  path = WriteOwnModel("ext-ibug.h5");
  Edit(path, [&](h5::File& f) {
    std::vector<std::int32_t> ids = m.extension->ibug68_vertices;
    ids[30] = 30;
    f.Delete("/reanimate/landmarks/ibug68Vertices");
    f.WriteInt32("/reanimate/landmarks/ibug68Vertices", ids.data(), {68});
  });
  ExpectRejected(path, "/reanimate/landmarks/ibug68Vertices[30]", {"found 30"});
  path = WriteOwnModel("ext-ibug-67.h5");
  Edit(path, [&](h5::File& f) {
    f.Delete("/reanimate/landmarks/ibug68Vertices");
    f.WriteInt32("/reanimate/landmarks/ibug68Vertices", m.extension->ibug68_vertices.data(), {67});
  });
  ExpectRejected(path, "/reanimate/landmarks/ibug68Vertices", {"[67]"});
  path = WriteOwnModel("ext-teeth.h5");
  Edit(path, [&](h5::File& f) {
    const std::vector<std::int32_t> lower = {26, 26};
    f.Delete("/reanimate/teeth/lowerTeethVertices");
    f.WriteInt32("/reanimate/teeth/lowerTeethVertices", lower.data(), {2});
  });
  ExpectRejected(path, "/reanimate/teeth/lowerTeethVertices[1]", {"not listed before"});
  path = WriteOwnModel("ext-chin.h5");
  Edit(path, [](h5::File& f) { ReplaceInt32Scalar(f, "/reanimate/teeth/chinVertex", 99); });
  ExpectRejected(path, "/reanimate/teeth/chinVertex", {"found 99"});
  path = WriteOwnModel("ext-coefficients.h5");
  Edit(path, [](h5::File& f) {
    ReplaceFloat32(f, "/reanimate/expressionExamples/coefficients", std::vector<float>(12, 0.0f), {3, 4});
  });
  ExpectRejected(path, "/reanimate/expressionExamples/coefficients", {"KE=5"});
  path = WriteOwnModel("ext-identity-coefficients.h5");
  Edit(path, [](h5::File& f) {
    ReplaceFloat32(f, "/reanimate/identityExamples/shapeCoefficients", std::vector<float>(6, 0.0f), {2, 3});
  });
  ExpectRejected(path, "/reanimate/identityExamples/shapeCoefficients", {"KS=4"});
  path = WriteOwnModel("ext-identity-missing.h5");
  Edit(path, [](h5::File& f) { f.Delete("/reanimate/identityExamples/colorCoefficients"); });
  ExpectRejected(path, "/reanimate/identityExamples/colorCoefficients", {"missing"});
  path = WriteOwnModel("ext-options.h5");
  Edit(path, [](h5::File& f) {
    f.Delete("/reanimate/provenance/options");
    f.WriteString("/reanimate/provenance/options", "{not json");
  });
  ExpectRejected(path, "/reanimate/provenance/options", {"JSON"});
  path = WriteOwnModel("ext-time.h5");
  Edit(path, [](h5::File& f) {
    f.Delete("/reanimate/provenance/buildTime");
    f.WriteString("/reanimate/provenance/buildTime", "yesterday");
  });
  ExpectRejected(path, "/reanimate/provenance/buildTime", {"ISO 8601"});
  path = WriteOwnModel("ext-dataset.h5");
  Edit(path, [](h5::File& f) {
    f.Delete("/reanimate");
    f.WriteInt32Scalar("/reanimate", 1);
  });
  ExpectRejected(path, "/reanimate", {"a group"});
}

TEST(ModelSchema, NamesFormatAndVersionAndHasTheNodeLists) {
  const nlohmann::json& schema = EmbeddedSchema("model");
  EXPECT_EQ(schema.at("format"), kModelExtensionFormat);
  EXPECT_EQ(schema.at("version").at("major"), kModelExtensionMajor);
  EXPECT_EQ(schema.at("version").at("minor"), kModelExtensionMinor);
  for (const char* list : {"nodes", "block_nodes", "extension_header_nodes", "extension_nodes"}) {
    EXPECT_FALSE(schema.at("hdf5").at(list).empty()) << list;
  }
  // The generic checker alone accepts our own file's extension (the reader adds the semantic checks).
  const std::string path = WriteOwnModel("schema-only.h5");
  const h5::File f = h5::File::OpenRead(path);
  SchemaDims dims{{"N", 30}, {"KS", 4}, {"KC", 3}, {"KE", 5}};
  EXPECT_NO_THROW(CheckHdf5AgainstSchema(f, schema["hdf5"]["extension_header_nodes"], &dims));
  EXPECT_NO_THROW(CheckHdf5AgainstSchema(f, schema["hdf5"]["extension_nodes"], &dims));
  EXPECT_EQ(dims.at("E"), 3);
  EXPECT_EQ(dims.at("I"), 2);
}

}  // namespace
}  // namespace mm
