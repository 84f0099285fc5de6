// The model builder (`mm-build SCANS/ -o model.h5`, seed paper sections 2.3 to 2.5) on a small dataset of
// the synthetic scanner, checked against what the scanner knows: the head motion of every scan (alignment,
// section 2.4), the teeth meshes (teeth, section 2.4), the generator coordinates of every pixel (identities
// joined to the expression reference, section 2.5); and as a user runs it: a valid model file, resumption
// after a kill without redoing finished scans and with the same model, per-scan jobs, bad scans named.
#include "builder/model/model_build.h"

#include <CGAL/AABB_traits.h>
#include <CGAL/AABB_tree.h>
#include <CGAL/AABB_triangle_primitive.h>
#include <CGAL/Simple_cartesian.h>
#include <gtest/gtest.h>
#include <signal.h>
#include <sys/file.h>
#include <sys/wait.h>
#include <unistd.h>

#include <chrono>
#include <filesystem>
#include <fstream>
#include <iterator>
#include <map>
#include <nlohmann/json.hpp>
#include <thread>

#include "builder/core/cylinder.h"
#include "builder/core/mesh_io.h"
#include "builder/correspondence/correspondence_truth.h"
#include "builder/model/teeth.h"
#include "builder/synth/head_model.h"
#include "formats/error.h"
#include "formats/ground_truth.h"
#include "formats/model_file.h"
#include "formats/options.h"
#include "formats/version.h"

namespace mm {
namespace {

namespace fs = std::filesystem;

const std::string kScratch = std::string(MM_BINARY_DIR) + "/test-scratch/model-build";
const std::string kBin = std::string(MM_BINARY_DIR) + "/bin/";

// The expressions and identities of the test dataset: the reference, the closed mouth and the two teeth
// scans the builder needs, a few mouth shapes of every batch, and five identities.
const char* kOnly =
    "expressions/open-2,expressions/closed,expressions/sil,expressions/aa,expressions/PP,expressions/open-4,"
    "expressions/ou,expressions/smile,expressions/teeth-upper,expressions/teeth-lower,identities/id-000,"
    "identities/id-001,identities/id-002,identities/id-003,identities/id-004";
constexpr int kExpressions = 10, kIdentities = 5;

int Shell(const std::string& command) {
  const int status = std::system(command.c_str());
  return WIFEXITED(status) ? WEXITSTATUS(status) : -1;
}

// Serialises the processes ctest runs in parallel around the shared dataset and build.
class ScratchLock {
 public:
  ScratchLock() {
    fs::create_directories(kScratch);
    fd_ = ::open((kScratch + "/.lock").c_str(), O_CREAT | O_RDWR, 0644);
    if (fd_ >= 0) ::flock(fd_, LOCK_EX);
  }
  ~ScratchLock() {
    if (fd_ >= 0) ::close(fd_);
  }

 private:
  int fd_ = -1;
};

// The test dataset, made again whenever mm-synth has been rebuilt (the marker names the binary's time).
std::string Dataset() {
  std::string dir = kScratch + "/data";
  ScratchLock lock;
  const std::string generator =
      std::to_string(fs::last_write_time(kBin + "mm-synth").time_since_epoch().count()) + "\n";
  std::string marker;
  if (fs::exists(dir + "/.complete")) {
    std::ifstream in(dir + "/.complete");
    marker.assign(std::istreambuf_iterator<char>(in), std::istreambuf_iterator<char>());
  }
  if (marker != generator) {
    fs::remove_all(dir);
    EXPECT_EQ(Shell(kBin + "mm-synth --out " + dir + " --no-previews --quiet --only " + kOnly), 0);
    std::ofstream(dir + "/.complete") << generator;
  }
  return dir;
}

ModelBuildOptions TestOptions(const std::string& work) {
  ModelBuildOptions options;
  options.work_dir = work;
  options.correspond.write_previews = false;
  return options;
}

struct Built {
  BuildInputs inputs;
  ModelBuildReport report;
  ModelFile model;
};

// The model of the dataset, built once per process (later processes find every match in the cache).
const Built& SharedBuild() {
  static const Built built = [] {
    const std::string data = Dataset();
    ScratchLock lock;
    Built b;
    const ModelBuildOptions options = TestOptions(kScratch + "/work");
    b.inputs = DiscoverInputs(data, options);
    b.model = BuildModel(b.inputs, options, &b.report);
    return b;
  }();
  return built;
}

Eigen::Matrix3Xf Points(const Eigen::VectorXf& v) {
  return Eigen::Map<const Eigen::Matrix3Xf>(v.data(), 3, v.size() / 3);
}

RigidMotion TrueMotion(const nlohmann::json& truth, const std::string& scan) {
  const nlohmann::json& m = truth.at("scans").at(scan).at("motion");
  RigidMotion motion;
  for (int r = 0; r < 3; ++r) {
    for (int c = 0; c < 3; ++c) motion.rotation(r, c) = m.at("rotation")[r][c].get<double>();
    motion.translation_mm[r] = m.at("translation_mm")[r].get<double>();
  }
  return motion;
}

// scan frame -> reference frame as the scanner made them: p_ref = M_ref(M_scan^-1(p)).
Eigen::Vector3d TrueToReference(const RigidMotion& scan, const RigidMotion& reference, const Eigen::Vector3d& p) {
  return reference.Apply(scan.rotation.transpose() * (p - scan.translation_mm));
}

TEST(ModelBuild, WritesAValidModelWithBothSetsAndEveryExample) {
  const Built& b = SharedBuild();
  const ModelFile& m = b.model;
  EXPECT_EQ(b.report.expressions, kExpressions);
  EXPECT_EQ(b.report.identities, kIdentities);
  // Section 2.5: p - 1 identity components, m - 1 expression components, texture from identities.
  EXPECT_EQ(m.shape.num_components(), kIdentities - 1);
  EXPECT_EQ(m.color.num_components(), kIdentities - 1);
  ASSERT_TRUE(m.expression.has_value());
  EXPECT_EQ(m.expression->num_components(), kExpressions - 1);
  ASSERT_TRUE(m.extension.has_value());
  const ModelExtension& ext = *m.extension;
  // Provenance: the version and the commit this build was made from (formats/version.h; "unknown" only
  // outside a git checkout).
  EXPECT_EQ(ext.provenance.toolkit_version, ToolkitVersion());
  EXPECT_EQ(ext.provenance.git_commit, GitCommit());
  ASSERT_EQ(ext.expression_examples.size(), static_cast<size_t>(kExpressions));
  ASSERT_EQ(ext.identity_examples.size(), static_cast<size_t>(kIdentities));
  // Every example is reproduced by eq. (5) with its stored coefficients: the closed mouth is the zero
  // displacement, the reference (open-2) opens the lips by millimetres.
  const int n = m.shape.num_vertices();
  for (const ExpressionExample& e : ext.expression_examples) {
    const Eigen::VectorXf d = m.expression->mean + m.expression->basis * e.coefficients;
    if (e.label == "closed") {
      EXPECT_LT(d.cwiseAbs().maxCoeff(), 1e-3) << e.label;
    } else if (e.label == "aa") {
      EXPECT_GT(d.cwiseAbs().maxCoeff(), 5.0) << e.label;
    }
  }
  // Segments: skin, lips, the inner mouth, both teeth rows; the teeth rig's chin vertex on the face.
  std::vector<int> count(kNumSegments, 0);
  for (std::uint8_t s : ext.vertex_segments) ++count[s];
  // Lips: the vermilion (about 50 x 15 mm) at the reference mesh's 1.2 mm spacing.
  EXPECT_GT(count[static_cast<int>(Segment::kLips)], 150);
  EXPECT_EQ(count[static_cast<int>(Segment::kMouthInterior)], b.report.inner_mouth_vertices);
  EXPECT_GT(b.report.inner_mouth_vertices, 50);
  EXPECT_GT(b.report.upper_teeth_vertices, 100);
  EXPECT_GT(b.report.lower_teeth_vertices, 100);
  EXPECT_GE(ext.teeth.chin_vertex, 0);
  EXPECT_LT(ext.teeth.chin_vertex, b.report.face_vertices);
  EXPECT_EQ(n, b.report.vertices);
  // The file: written atomically, accepted by the reader's checks, same numbers read back.
  const std::string path = kScratch + "/model-" + std::to_string(::getpid()) + ".h5";
  WriteModelFile(m, path);
  const ModelFile again = ReadModelFile(path);
  EXPECT_EQ(again.shape.mean, m.shape.mean);
  EXPECT_EQ(again.expression->basis, m.expression->basis);
  EXPECT_EQ(Shell(kBin + "mm-inspect --brief " + path + " > /dev/null"), 0);
  fs::remove(path);
}

TEST(ModelBuild, AlignmentRecoversTheScannersHeadMotion) {
  const Built& b = SharedBuild();
  const nlohmann::json truth = nlohmann::json::parse(std::ifstream(Dataset() + "/ground-truth/truth.json"));
  const RigidMotion reference = TrueMotion(truth, "expressions/open-2");
  ASSERT_EQ(b.report.alignments.size(), static_cast<size_t>(kExpressions));
  double worst_angle = 0, worst_mm = 0;
  for (const ExampleAlignment& a : b.report.alignments) {
    const std::string name = "expressions/" + fs::path(a.scan_path).stem().string();
    const RigidMotion scan = TrueMotion(truth, name);
    // Rotation error in degrees.
    const Eigen::Matrix3d true_rotation = reference.rotation * scan.rotation.transpose();
    const double angle = Eigen::AngleAxisd(a.to_reference.rotation * true_rotation.transpose()).angle() * 180 / M_PI;
    EXPECT_LT(angle, 0.25) << name;
    worst_angle = std::max(worst_angle, angle);
    // Position error at the face's landmarks of the upper face (eyes, nasion, nose tip) in mm: what the
    // alignment must get right so that the upper teeth stay fixed to the head.
    for (const char* landmark : {"eye_inner_left", "eye_outer_right", "nose_tip", "nasion"}) {
      const auto& l = truth["scans"][name]["landmarks"];
      if (!l.contains(landmark)) continue;
      Eigen::Vector3d p;
      for (int i = 0; i < 3; ++i) p[i] = l[landmark]["position_mm"][i].get<double>();
      const double error_mm = (a.to_reference.Apply(p) - TrueToReference(scan, reference, p)).norm();
      EXPECT_LT(error_mm, 0.5) << name << " " << landmark;
      worst_mm = std::max(worst_mm, error_mm);
    }
  }
  std::cout << "alignment: worst rotation error " << worst_angle << " deg, worst upper-face landmark error " << worst_mm
            << " mm\n";
}

TEST(ModelBuild, TeethSitWhereTheScannersTeethAre) {
  // The teeth of the model (section 2.4: extracted from the teeth scans, moved into the reference frame by
  // their alignment) against the scanner's own teeth meshes moved by the true head motions.
  const Built& b = SharedBuild();
  const std::string data = Dataset();
  const nlohmann::json truth = nlohmann::json::parse(std::ifstream(data + "/ground-truth/truth.json"));
  const RigidMotion reference = TrueMotion(truth, "expressions/open-2");
  for (const auto& [label, jaw] :
       {std::pair<std::string, Jaw>{"teeth-upper", Jaw::kUpper}, {"teeth-lower", Jaw::kLower}}) {
    const ExampleAlignment* alignment = nullptr;
    for (const ExampleAlignment& a : b.report.alignments) {
      if (fs::path(a.scan_path).stem() == label) alignment = &a;
    }
    ASSERT_NE(alignment, nullptr) << label;
    const TeethMesh teeth = ExtractTeeth(ReadScan(data + "/expressions/" + label + ".exr"), jaw);
    const TriMesh truth_mesh = ReadMesh(data + "/teeth/" + label + ".obj");
    const RigidMotion scan = TrueMotion(truth, "expressions/" + label);
    // The scanner's teeth surface in the reference frame (point-to-triangle distances, CGAL AABB tree).
    using Kernel = CGAL::Simple_cartesian<double>;
    std::vector<Kernel::Triangle_3> triangles;
    auto point = [&](int v) {
      const Eigen::Vector3d p =
          TrueToReference(scan, reference, truth_mesh.positions_mm[static_cast<size_t>(v)].cast<double>());
      return Kernel::Point_3(p.x(), p.y(), p.z());
    };
    for (const Eigen::Vector3i& t : truth_mesh.triangles) triangles.emplace_back(point(t[0]), point(t[1]), point(t[2]));
    using Primitive = CGAL::AABB_triangle_primitive<Kernel, std::vector<Kernel::Triangle_3>::const_iterator>;
    CGAL::AABB_tree<CGAL::AABB_traits<Kernel, Primitive>> tree(triangles.begin(), triangles.end());
    double sum2 = 0;
    for (int i = 0; i < teeth.points_mm.cols(); ++i) {
      const Eigen::Vector3d found =
          alignment->to_reference.Apply(Eigen::Vector3d(teeth.points_mm.col(i).cast<double>()));
      sum2 += tree.squared_distance(Kernel::Point_3(found.x(), found.y(), found.z()));
    }
    // Within the 0.5 mm RMS.
    const double rms = std::sqrt(sum2 / static_cast<double>(teeth.points_mm.cols()));
    EXPECT_LT(rms, 0.5) << label;
    RecordProperty(label + "_rms_mm", std::to_string(rms));
    std::cout << label << ": teeth within " << rms << " mm RMS of the scanner's teeth surface\n";
  }
}

TEST(ModelBuild, IdentitiesAreJoinedAtTheirTrueCorrespondingPoints) {
  // Section 2.5: every identity resampled into the expression reference's vertices through the closed-mouth
  // scan. Vertex k of identity j must be the anatomical point of the reference's vertex k (same generator
  // coordinates); measured after the best rigid fit (the model stores identities in the reference frame).
  const Built& b = SharedBuild();
  const std::string data = Dataset();
  const ModelFile& m = b.model;
  const CylindricalScan reference = ReadScan(data + "/expressions/open-2.exr");
  const ScanGroundTruth reference_truth = ReadGroundTruth(data + "/ground-truth/expressions/open-2.mmgt");
  double total = 0;
  for (const IdentityExample& id : m.extension->identity_examples) {
    const Eigen::Matrix3Xf shape = Points(m.shape.mean + m.shape.basis * id.shape_coefficients);
    const CylindricalScan scan = ReadScan(data + "/identities/" + id.label + ".exr");
    const ScanGroundTruth truth = ReadGroundTruth(data + "/ground-truth/identities/" + id.label + ".mmgt");
    const GroundTruthLocator locator(truth, scan);
    std::vector<Eigen::Vector3d> found, wanted;
    for (int k = 0; k < b.report.face_vertices; k += 3) {
      const Eigen::Vector2f h_phi = m.extension->reference_h_phi.col(k);
      const int row = static_cast<int>(std::lround(reference.height / 2.0 - h_phi[0] / reference.mm_per_h_step));
      const int col = static_cast<int>(std::lround(reference.width / 2.0 + h_phi[1] / reference.radians_per_phi_step));
      const size_t pixel = reference.index(row, col);
      const float u = reference_truth.u[pixel], v = reference_truth.v[pixel];
      if (reference_truth.part[pixel] != 1 || std::abs(u) > 1.0f || v < -120 || v > 60) continue;  // face skin
      Eigen::Vector3f q;
      if (!locator.TruePoint(1, u, v, &q)) continue;
      found.push_back(shape.col(k).cast<double>());
      wanted.push_back(q.cast<double>());
    }
    ASSERT_GT(found.size(), 2000u) << id.label;
    Eigen::Matrix3Xd f(3, static_cast<Eigen::Index>(found.size())), w(3, static_cast<Eigen::Index>(found.size()));
    for (size_t i = 0; i < found.size(); ++i) {
      f.col(static_cast<Eigen::Index>(i)) = found[i];
      w.col(static_cast<Eigen::Index>(i)) = wanted[i];
    }
    const SimilarityTransform fit = AbsoluteOrientation(f, w);
    double sum = 0;
    for (Eigen::Index i = 0; i < f.cols(); ++i) sum += (fit.Apply(Eigen::Vector3d(f.col(i))) - w.col(i)).norm();
    const double mean = sum / static_cast<double>(f.cols());
    RecordProperty(id.label + "_mean_mm", std::to_string(mean));
    EXPECT_LT(mean, 3.0) << id.label;
    total += mean;
  }
  const double mean_all = total / static_cast<double>(m.extension->identity_examples.size());
  std::cout << "identities joined: mean error " << mean_all << " mm\n";
  EXPECT_LT(mean_all, 2.5);
}

// iBUG-68 mirror pairs (subject's right, subject's left) and the midline points.
const std::vector<std::pair<int, int>> kIbugMirror = {
    {0, 16},  {1, 15},  {2, 14},  {3, 13},  {4, 12},  {5, 11},  {6, 10},  {7, 9},   {17, 26}, {18, 25},
    {19, 24}, {20, 23}, {21, 22}, {31, 35}, {32, 34}, {36, 45}, {37, 44}, {38, 43}, {39, 42}, {40, 47},
    {41, 46}, {48, 54}, {49, 53}, {50, 52}, {59, 55}, {58, 56}, {60, 64}, {61, 63}, {67, 65}};
const std::vector<int> kIbugMidline = {8, 27, 28, 29, 30, 33, 51, 57, 62, 66};

TEST(ModelBuild, KnowsWhereTheSixtyEightIbugPointsAre) {
  // mm-synth annotates the reference scan (open-2) by hand, as a lab would (expressions/open-2.landmarks.json);
  // the builder puts each point on the nearest face vertex. Each vertex, where the reference scan shows it,
  // against the generator's true point on the reference subject (ground-truth/truth.json).
  const Built& b = SharedBuild();
  const std::string data = Dataset();
  const ModelFile& m = b.model;
  const ModelExtension& ext = *m.extension;
  EXPECT_EQ(b.inputs.reference_landmarks, data + "/expressions/open-2.landmarks.json");
  ASSERT_EQ(ext.ibug68_vertices.size(), 68u);
  EXPECT_EQ(SummarizeModel(m)["extension"]["ibug68_on_mesh"], 68);  // what mm-inspect reports
  const Eigen::Matrix3Xf mean = Points(m.shape.mean);
  // The Basel layout: "ibug68.NN" at the vertex's mean position, beside the named landmarks.
  std::map<std::string, Eigen::Vector3f> named;
  for (const ModelLandmark& l : m.landmarks) named[l.id] = l.coordinates;
  for (const char* id : {"mouth.corner.left", "mouth.corner.right", "lipline.centre", "chin.tip", "nose.tip"}) {
    EXPECT_EQ(named.count(id), 1u) << id;
  }
  for (int i = 0; i < 68; ++i) {
    const int v = ext.ibug68_vertices[static_cast<size_t>(i)];
    ASSERT_GE(v, 0) << i;
    ASSERT_LT(v, b.report.face_vertices) << i;  // on the face, not the inner mouth or the teeth
    char id[16];
    std::snprintf(id, sizeof(id), "ibug68.%02d", i);
    ASSERT_EQ(named.count(id), 1u) << id;
    EXPECT_EQ(named[id], Eigen::Vector3f(mean.col(v))) << id;
  }
  const CylindricalScan reference = ReadScan(data + "/expressions/open-2.exr");
  const nlohmann::json truth = nlohmann::json::parse(std::ifstream(data + "/ground-truth/truth.json"));
  const nlohmann::json& true_points = truth.at("scans").at("expressions/open-2").at("ibug68");
  ASSERT_EQ(true_points.size(), 68u);
  // The mesh has a vertex every 2 pixels (1.23 mm of height, about 2.2 mm of arc at the face's radius), so
  // a point lies within half a cell's diagonal, 1.3 mm, of one on a surface facing the axis; within twice
  // that where the surface slopes 60 degrees away from the cylinder, or where the scan has no data at the
  // point itself (eye corners, the lips' inner edges: the annotation is then on the nearest pixel with data,
  // the vertex the nearest of those). The inner lip contour and the mouth corners lie on the border of the
  // reference's mouth opening, which the face mesh leaves out with up to 4 pixels (2.5 mm of height) of
  // missing data around it (MouthSegmentationOptions::opening_growth_px): 2.5 mm more there.
  auto on_opening_border = [](int i) { return i == 48 || i == 54 || i >= 60; };
  double sum = 0, worst = 0, sum_face = 0, worst_face = 0;
  int worst_id = -1;
  for (int i = 0; i < 68; ++i) {
    const int v = ext.ibug68_vertices[static_cast<size_t>(i)];
    const Eigen::Vector2f h_phi = ext.reference_h_phi.col(v);
    const double row = reference.height / 2.0 - h_phi[0] / reference.mm_per_h_step;
    const double col = reference.width / 2.0 + h_phi[1] / reference.radians_per_phi_step;
    const size_t pixel = reference.index(static_cast<int>(std::lround(row)), static_cast<int>(std::lround(col)));
    ASSERT_TRUE(reference.valid[pixel]) << i;  // reference mesh vertices sit on pixels with data
    const Eigen::Vector3d found = ScanPoint(reference, row, col, reference.radius_mm[pixel]);
    Eigen::Vector3d wanted;
    for (int k = 0; k < 3; ++k) wanted[k] = true_points[static_cast<size_t>(i)]["position_mm"][k].get<double>();
    const double d = (found - wanted).norm();
    EXPECT_LT(d, on_opening_border(i) ? 5.1 : 2.6) << "iBUG point " << i;
    sum += d;
    if (d > worst) {
      worst = d;
      worst_id = i;
    }
    if (!on_opening_border(i)) {
      sum_face += d;
      worst_face = std::max(worst_face, d);
    }
  }
  const double mean_mm = sum / 68, mean_face_mm = sum_face / 58;
  // Mean: a uniformly placed point is on average 0.7 mm from the nearest corner of a 1.23 x 2.2 mm cell.
  EXPECT_LT(mean_mm, 1.0);
  RecordProperty("ibug68_mean_mm", std::to_string(mean_mm));
  RecordProperty("ibug68_max_mm", std::to_string(worst));
  std::cout << "iBUG-68 vertices against the true points on the reference: mean " << mean_mm << " mm, max " << worst
            << " mm (point " << worst_id << "); without the 10 on the mouth opening's border: mean " << mean_face_mm
            << " mm, max " << worst_face << " mm\n";
  // Left and right as in a photograph: the subject's right (iBUG 36, 48, 0, ...) at -x of the head, its
  // mirror point at +x, the midline between them. The model's frame is the reference scan's; the head's own
  // frame is that without the reference scan's head motion.
  const RigidMotion motion = TrueMotion(truth, "expressions/open-2");
  auto in_head = [&](int i) -> Eigen::Vector3d {
    const Eigen::Vector3d p = mean.col(ext.ibug68_vertices[static_cast<size_t>(i)]).cast<double>();
    return motion.rotation.transpose() * (p - motion.translation_mm);
  };
  for (int i : kIbugMidline) EXPECT_NEAR(in_head(i).x(), 0.0, 2.0) << "midline point " << i;
  for (const auto& [right, left] : kIbugMirror) {
    EXPECT_LT(in_head(right).x(), -3.0) << right;
    EXPECT_GT(in_head(left).x(), 3.0) << left;
    // The mean of symmetric heads is symmetric, up to the correspondence's error (section 2.5: 1.7 mm mean).
    EXPECT_NEAR(in_head(right).y(), in_head(left).y(), 2.5) << right << " and " << left;
  }
}

TEST(ModelBuild, WithoutAnAnnotationKnowsTheSixPointsItFindsItself) {
  // A dataset without REFERENCE.landmarks.json: the iBUG points the builder locates itself (mouth corners
  // and lip line from the lipstick, chin and nose tips on the midline), as before annotations were read.
  const Built& annotated = SharedBuild();
  const std::string data = Dataset();
  ModelBuildOptions options = TestOptions(kScratch + "/work");
  BuildInputs inputs = DiscoverInputs(data, options);
  inputs.reference_landmarks.clear();
  ModelFile m;
  {
    ScratchLock lock;  // the shared cache: every match is found there, only the assembly runs
    m = BuildModel(inputs, options);
  }
  const std::vector<std::int32_t>& ibug = m.extension->ibug68_vertices;
  for (int i = 0; i < 68; ++i) {
    const bool known = i == 8 || i == 30 || i == 48 || i == 54 || i == 62 || i == 66;
    EXPECT_EQ(ibug[static_cast<size_t>(i)] >= 0, known) << i;
  }
  for (const ModelLandmark& l : m.landmarks) EXPECT_EQ(l.id.rfind("ibug68.", 0), std::string::npos) << l.id;
  // The mouth corners found from the lipstick against the annotated ones, on the mean face: each within the
  // grid's 1.3 mm of the cheilion, the annotated one within 2.6 mm of it on the mouth opening's border.
  const Eigen::Matrix3Xf own = Points(m.shape.mean), from_annotation = Points(annotated.model.shape.mean);
  for (int i : {48, 54}) {
    const float d = (own.col(ibug[static_cast<size_t>(i)]) -
                     from_annotation.col(annotated.model.extension->ibug68_vertices[static_cast<size_t>(i)]))
                        .norm();
    EXPECT_LT(d, 1.3f + 2.6f) << i;
    std::cout << "mouth corner " << i << ": found from the lipstick " << d << " mm from the annotated one\n";
  }
  // A named annotation file that is not there is an error naming it, before any work.
  options.reference_landmarks = data + "/no-such.landmarks.json";
  try {
    DiscoverInputs(data, options);
    ADD_FAILURE() << "a missing annotation must stop the build";
  } catch (const FormatError& e) {
    EXPECT_NE(std::string(e.what()).find("no-such.landmarks.json"), std::string::npos) << e.what();
  }
}

TEST(ModelBuild, ResumesAfterAKillWithoutRedoingScansAndGivesTheSameModel) {
  const std::string data = Dataset();
  const std::string work = kScratch + "/resume-" + std::to_string(::getpid());
  fs::remove_all(work);
  const std::string command = kBin + "mm-build " + data + " -o " + work + "/model.h5 --work " + work +
                              "/w --quiet --no-previews > /dev/null 2>&1";
  // Start the build, kill it once a few scans are finished.
  const pid_t child = ::fork();
  ASSERT_GE(child, 0);
  if (child == 0) {
    ::execl("/bin/sh", "sh", "-c", ("exec " + command).c_str(), static_cast<char*>(nullptr));
    ::_exit(127);
  }
  auto finished = [&] {
    int n = 0;
    if (fs::exists(work + "/w/cache")) {
      for (const auto& e : fs::directory_iterator(work + "/w/cache")) {
        const std::string name = e.path().filename().string();
        n += name.size() > 8 && name.substr(name.size() - 8) == ".corr.h5";
      }
    }
    return n;
  };
  const auto start = std::chrono::steady_clock::now();
  while (finished() < 4 && std::chrono::steady_clock::now() - start < std::chrono::minutes(3)) {
    std::this_thread::sleep_for(std::chrono::milliseconds(100));
  }
  ::kill(child, SIGKILL);
  int status = 0;
  ::waitpid(child, &status, 0);
  const int done_before = finished();
  ASSERT_GE(done_before, 4);
  EXPECT_FALSE(fs::exists(work + "/model.h5"));
  // Every finished match (written atomically, so complete) with its modification time.
  std::map<std::string, fs::file_time_type> cached;
  for (const auto& e : fs::directory_iterator(work + "/w/cache")) cached[e.path().string()] = e.last_write_time();
  // Run again: finishes, and reuses every finished match: none is computed and written again.
  ASSERT_EQ(Shell(kBin + "mm-build " + data + " -o " + work + "/model.h5 --work " + work +
                  "/w --quiet --no-previews > /dev/null 2>&1"),
            0);
  int kept = 0;
  for (const auto& [path, time] : cached) kept += fs::exists(path) && fs::last_write_time(path) == time;
  EXPECT_EQ(kept, static_cast<int>(cached.size()));
  const nlohmann::json report = nlohmann::json::parse(std::ifstream(work + "/w/report.json"));
  // ... and made no match under another name: the cache holds one direct match per scan and one
  // bootstrapped match per scan of a later batch, as an uninterrupted build makes.
  int reused = 0, matches = 0, entries_reused = 0, entries_computed = 0;
  for (const char* stage : {"expression_correspondence", "identity_correspondence"}) {
    for (const auto& s : report.at(stage).at("scans")) {
      reused += s.at("from_cache").get<bool>();
      matches += 1 + static_cast<int>(s.contains("bootstrap_color_residual"));
      entries_reused += s.at("matches_reused").get<int>();
      entries_computed += s.at("matches_computed").get<int>();
    }
  }
  EXPECT_EQ(finished(), matches);
  EXPECT_GE(reused, 1);  // scans whose written match (direct, or bootstrapped) was among the finished ones
  // The report counts every cache entry the resumed build reused (it once said "7 reused" of 16).
  EXPECT_EQ(entries_reused, done_before);
  EXPECT_EQ(entries_computed, matches - done_before);
  // The same model as an uninterrupted build (every number; only the build time differs).
  const ModelFile resumed = ReadModelFile(work + "/model.h5");
  const ModelFile& fresh = SharedBuild().model;
  EXPECT_EQ(resumed.shape.mean, fresh.shape.mean);
  EXPECT_EQ(resumed.shape.basis, fresh.shape.basis);
  EXPECT_EQ(resumed.color.mean, fresh.color.mean);
  EXPECT_EQ(resumed.expression->basis, fresh.expression->basis);
  EXPECT_EQ(resumed.expression->variance, fresh.expression->variance);
  EXPECT_EQ(resumed.shape.cells, fresh.shape.cells);
  fs::remove_all(work);
}

TEST(ModelBuild, PerScanJobsFeedTheAssembly) {
  const std::string data = Dataset();
  const std::string work = kScratch + "/jobs-" + std::to_string(::getpid());
  fs::remove_all(work);
  const ModelBuildOptions options = TestOptions(work);
  const BuildInputs inputs = DiscoverInputs(data, options);
  ASSERT_EQ(inputs.num_jobs(), kExpressions + kIdentities);
  // Every scan's job (as separate tasks of a batch system would run them), then the assembly: it finds
  // every direct match in the cache (the bootstrapped ones of batches 2 and 3 are its own work).
  for (int job = 0; job < inputs.num_jobs(); ++job) RunScanJob(inputs, options, job);
  EXPECT_THROW(RunScanJob(inputs, options, inputs.num_jobs()), OptionsError);
  ModelBuildReport report;
  const ModelFile model = BuildModel(inputs, options, &report);
  for (const StageScanReport& s : report.identity_stage.scans) EXPECT_TRUE(s.from_cache) << s.scan_path;
  for (const StageScanReport& s : report.expression_stage.scans) {
    if (s.method != "bootstrap") {
      EXPECT_TRUE(s.from_cache) << s.scan_path;
    }
  }
  EXPECT_EQ(model.shape.mean, SharedBuild().model.shape.mean);
  fs::remove_all(work);
}

// An output that cannot be written failed only after the whole build (and ingest only after its ray
// casting); now before any work, and --job outside the jobs is bad usage instead of a full build.
TEST(ModelBuild, FailsBeforeAnyWorkWhenTheOutputCannotBeWrittenOrTheJobIsOutOfRange) {
  const std::string data = Dataset();
  const std::string work = kScratch + "/unwritable-" + std::to_string(::getpid());
  fs::remove_all(work);
  const std::string log = work + ".log";
  EXPECT_EQ(Shell(kBin + "mm-build " + data + " -o /proc/mm-test-model.h5 --work " + work + " --quiet 2> " + log), 1);
  std::ifstream in(log);
  const std::string err((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
  EXPECT_NE(err.find("/proc/mm-test-model.h5: output"), std::string::npos) << err;
  EXPECT_FALSE(fs::exists(work + "/cache")) << "the build started";
  for (const std::string job : {"-1", "0.5", "1e10", "99"}) {
    EXPECT_EQ(
        Shell(kBin + "mm-build " + data + " -o " + work + "/m.h5 --work " + work + " --job " + job + " 2> " + log), 2)
        << job;
  }
  EXPECT_FALSE(fs::exists(work + "/cache")) << "a job ran";
  // Ingest: refused before the mesh is read or a ray cast.
  std::ofstream(work + "/tri.obj") << "v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 3\n";
  EXPECT_EQ(Shell(kBin + "mm-build ingest " + work + "/tri.obj -o /proc/mm-test-scan.exr 2> " + log), 1);
  std::ifstream ingest_log(log);
  const std::string ingest_err((std::istreambuf_iterator<char>(ingest_log)), std::istreambuf_iterator<char>());
  EXPECT_NE(ingest_err.find("/proc/mm-test-scan.exr: output"), std::string::npos) << ingest_err;
  EXPECT_EQ(ingest_err.find("casting"), std::string::npos) << ingest_err;
  fs::remove_all(work);
  fs::remove(log);
}

TEST(ModelBuild, BadOptionsAreRejectedByName) {
  ModelBuildOptions options;
  EXPECT_NE(OptionsProblem(options).find("ModelBuildOptions.work_dir"), std::string::npos) << OptionsProblem(options);
  options.work_dir = "/tmp/unused";
  EXPECT_EQ(OptionsProblem(options), "");
  options.teeth_occlusion_cell_mm = 0;
  EXPECT_EQ(OptionsProblem(options), "ModelBuildOptions.teeth_occlusion_cell_mm = 0: must be > 0");
  EXPECT_THROW(DiscoverInputs("/nonexistent", options), OptionsError);
  options = {};
  options.work_dir = "/tmp/unused";
  options.chin_min_below_lip_line_mm = 50;
  EXPECT_NE(OptionsProblem(options).find("chin_min_below_lip_line_mm = 50"), std::string::npos);
}

TEST(ModelBuild, BadScansAreNamedAndSkippedOrStopTheBuild) {
  const std::string data = Dataset();
  // The folder layout (no manifest): expressions/ and identities/, with one broken scan.
  const std::string dir = kScratch + "/layout-" + std::to_string(::getpid());
  fs::remove_all(dir);
  fs::create_directories(dir + "/expressions");
  fs::create_directories(dir + "/identities");
  for (const auto& e : fs::directory_iterator(data + "/expressions")) {
    fs::create_symlink(e.path(), dir + "/expressions/" + e.path().filename().string());
  }
  for (const auto& e : fs::directory_iterator(data + "/identities")) {
    fs::create_symlink(e.path(), dir + "/identities/" + e.path().filename().string());
  }
  std::ofstream(dir + "/identities/broken.exr") << "not an EXR file";
  ModelBuildOptions options = TestOptions(dir + "/work");
  try {
    DiscoverInputs(dir, options);
    ADD_FAILURE() << "a broken scan must stop the build";
  } catch (const FormatError& e) {
    EXPECT_NE(std::string(e.what()).find("broken.exr"), std::string::npos) << e.what();
  }
  options.skip_bad_scans = true;
  const BuildInputs inputs = DiscoverInputs(dir, options);
  ASSERT_EQ(inputs.skipped.size(), 1u);
  EXPECT_NE(inputs.skipped[0].find("broken.exr"), std::string::npos);
  EXPECT_EQ(inputs.identities.size(), static_cast<size_t>(kIdentities));
  EXPECT_EQ(fs::path(inputs.expression_reference).stem(), "open-2");
  // The tool: one line naming the file, non-zero exit.
  const std::string err = dir + "/err.txt";
  EXPECT_NE(Shell(kBin + "mm-build " + dir + " -o " + dir + "/m.h5 > /dev/null 2> " + err), 0);
  std::ifstream in(err);
  std::string first;
  std::getline(in, first);
  EXPECT_NE(first.find("broken.exr"), std::string::npos) << first;
  EXPECT_NE(Shell(kBin + "mm-build " + dir + "/nothing-here -o " + dir + "/m.h5 > /dev/null 2>&1"), 0);
  fs::remove_all(dir);
}

}  // namespace
}  // namespace mm
