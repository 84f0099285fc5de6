// Renderer benchmark: a 640 x 480 image of a 50,000-vertex head, our rasterizer against Mesa's software
// OpenGL (OSMesa) rendering the same mesh, same camera, same size, in the same run; plus the instance of
// eq. (5) and the pixel derivatives. Run pinned to one core:
//   taskset -c 0 build-rt/bin/mm_render_bench
// OSMesa's llvmpipe is told to rasterize in the calling thread (LP_NUM_THREADS=0) unless the variable is
// already set.
#include <benchmark/benchmark.h>

#include <Eigen/Geometry>
#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <ctime>
#include <functional>
#include <random>
#include <vector>

#include "runtime/model/morphable_model.h"
#include "runtime/render/camera.h"
#include "runtime/render/rasterizer.h"
#include "runtime/render/render_derivatives.h"

#ifdef MM_HAVE_OSMESA
#include <GL/gl.h>
#include <GL/osmesa.h>
#endif

namespace {

constexpr int kWidth = 640, kHeight = 480;

struct Scene {
  Eigen::Matrix3Xf vertices, albedo;
  Eigen::Matrix3Xi triangles;
  mm::RenderParameters params;
};

// A lat-long ellipsoid head (semi-axes 80, 100, 90 mm) with a nose, rings x segments quads: 224 x 224 gives
// 49,954 vertices and 99,904 triangles.
Scene MakeScene(int rings, int segments) {
  const double pi = 3.14159265358979323846;
  std::vector<Eigen::Vector3f> v;
  v.emplace_back(0.f, 100.f, 0.f);
  for (int i = 1; i < rings; ++i) {
    const double theta = pi * i / rings;
    for (int j = 0; j < segments; ++j) {
      const double phi = 2 * pi * j / segments;
      Eigen::Vector3d p(80 * std::sin(theta) * std::sin(phi), 100 * std::cos(theta),
                        90 * std::sin(theta) * std::cos(phi));
      const double dt = (theta - pi / 2) / 0.25, dp = std::remainder(phi, 2 * pi) / 0.2;
      p.z() += 25 * std::exp(-(dt * dt + dp * dp));
      v.push_back(p.cast<float>());
    }
  }
  v.emplace_back(0.f, -100.f, 0.f);
  const int n = static_cast<int>(v.size());
  Scene s;
  s.vertices.resize(3, n);
  s.albedo.resize(3, n);
  for (int i = 0; i < n; ++i) {
    s.vertices.col(i) = v[i];
    s.albedo.col(i) = Eigen::Vector3f(0.8f, 0.6f + 0.001f * v[i].y(), 0.5f);
  }
  std::vector<Eigen::Vector3i> tris;
  tris.reserve(static_cast<std::size_t>(2 * segments * rings));
  auto idx = [&](int ring, int seg) { return 1 + (ring - 1) * segments + (seg % segments); };
  for (int j = 0; j < segments; ++j) tris.emplace_back(0, idx(1, j), idx(1, j + 1));
  for (int i = 1; i < rings - 1; ++i) {
    for (int j = 0; j < segments; ++j) {
      tris.emplace_back(idx(i, j), idx(i + 1, j), idx(i + 1, j + 1));
      tris.emplace_back(idx(i, j), idx(i + 1, j + 1), idx(i, j + 1));
    }
  }
  for (int j = 0; j < segments; ++j) tris.emplace_back(n - 1, idx(rings - 1, j + 1), idx(rings - 1, j));
  s.triangles.resize(3, static_cast<int>(tris.size()));
  for (int t = 0; t < static_cast<int>(tris.size()); ++t) {
    Eigen::Vector3i tri = tris[t];
    if ((v[tri[1]] - v[tri[0]]).cross(v[tri[2]] - v[tri[0]]).dot(v[tri[0]] + v[tri[1]] + v[tri[2]]) < 0) {
      std::swap(tri[1], tri[2]);
    }
    s.triangles.col(t) = tri;
  }
  mm::RenderParameters p;
  p.rotation_rad = Eigen::Vector3d(0.1, 0.4, 0.0);
  p.light_direction = Eigen::Vector3d(0.5, 0.4, 1.0);
  p.focal_length_px = 1000;
  s.params = mm::FrameVertices(s.vertices, p, kWidth, kHeight, 0.9);
  return s;
}

const Scene& BenchScene() {
  static const Scene scene = MakeScene(224, 224);
  return scene;
}

mm::RenderOptions Options(bool cull, int antialias) {
  mm::RenderOptions o;
  o.width = kWidth;
  o.height = kHeight;
  o.cull_backfaces = cull;
  o.antialias = antialias;
  return o;
}

void RenderOurs(benchmark::State& state, bool cull, int antialias) {
  const Scene& s = BenchScene();
  mm::Renderer renderer;
  mm::RenderedImage image;
  const mm::RenderOptions options = Options(cull, antialias);
  for (auto _ : state) {
    renderer.Render(s.vertices, s.albedo, s.triangles, {}, s.params, options, &image);
    benchmark::DoNotOptimize(image.color.data());
  }
  state.counters["vertices"] = static_cast<double>(s.vertices.cols());
  state.counters["triangles"] = static_cast<double>(s.triangles.cols());
}

void BM_Ours(benchmark::State& state) { RenderOurs(state, false, 1); }
void BM_OursCullBackfaces(benchmark::State& state) { RenderOurs(state, true, 1); }
void BM_OursAntialias3(benchmark::State& state) { RenderOurs(state, false, 3); }
BENCHMARK(BM_Ours)->Unit(benchmark::kMillisecond);
BENCHMARK(BM_OursCullBackfaces)->Unit(benchmark::kMillisecond);
BENCHMARK(BM_OursAntialias3)->Unit(benchmark::kMillisecond);

#ifdef MM_HAVE_OSMESA
// The same mesh with fixed-function OpenGL: per-vertex lighting (ambient + one directional light with
// specular), z-buffer, the same pinhole camera (glFrustum from f and the image size). Normals are computed
// once outside the timed loop (ours recomputes them every frame); vertex arrays are client-side, passed
// every frame like ours.
struct OsMesa {
  OSMesaContext context = nullptr;
  std::vector<unsigned char> buffer;
  Eigen::Matrix3Xf normals;
  bool ok = false;

  OsMesa() {
    const Scene& s = BenchScene();
    context = OSMesaCreateContextExt(OSMESA_RGBA, 24, 0, 0, nullptr);
    if (context == nullptr) return;
    buffer.assign(static_cast<std::size_t>(kWidth) * kHeight * 4, 0);
    if (!OSMesaMakeCurrent(context, buffer.data(), GL_UNSIGNED_BYTE, kWidth, kHeight)) return;
    mm::ComputeVertexNormals(s.vertices, s.triangles, &normals);
    const mm::RenderParameters& p = s.params;
    const double near_mm = 10, far_mm = 10000, f = p.focal_length_px;
    glViewport(0, 0, kWidth, kHeight);
    glMatrixMode(GL_PROJECTION);
    glLoadIdentity();
    glFrustum(-0.5 * kWidth * near_mm / f, 0.5 * kWidth * near_mm / f, -0.5 * kHeight * near_mm / f,
              0.5 * kHeight * near_mm / f, near_mm, far_mm);
    glMatrixMode(GL_MODELVIEW);
    // Light first, in camera coordinates (identity modelview).
    glLoadIdentity();
    const float light_pos[4] = {static_cast<float>(p.light_direction.x()), static_cast<float>(p.light_direction.y()),
                                static_cast<float>(p.light_direction.z()), 0.0f};
    const float ambient[4] = {0.6f, 0.6f, 0.6f, 1}, diffuse[4] = {0.4f, 0.4f, 0.4f, 1}, none[4] = {0, 0, 0, 1};
    const float specular[4] = {0.04f, 0.04f, 0.04f, 1};
    glLightfv(GL_LIGHT0, GL_POSITION, light_pos);
    glLightfv(GL_LIGHT0, GL_AMBIENT, ambient);
    glLightfv(GL_LIGHT0, GL_DIFFUSE, diffuse);
    glLightfv(GL_LIGHT0, GL_SPECULAR, diffuse);
    glLightModelfv(GL_LIGHT_MODEL_AMBIENT, none);
    glLightModeli(GL_LIGHT_MODEL_LOCAL_VIEWER, GL_TRUE);
    glMaterialfv(GL_FRONT_AND_BACK, GL_SPECULAR, specular);
    glMaterialf(GL_FRONT_AND_BACK, GL_SHININESS, 20.0f);
    glEnable(GL_LIGHTING);
    glEnable(GL_LIGHT0);
    glEnable(GL_COLOR_MATERIAL);
    glColorMaterial(GL_FRONT_AND_BACK, GL_AMBIENT_AND_DIFFUSE);
    glShadeModel(GL_SMOOTH);
    glEnable(GL_DEPTH_TEST);
    glClearColor(0, 0, 0, 1);
    Eigen::Matrix4d model_view = Eigen::Matrix4d::Identity();
    model_view.topLeftCorner<3, 3>() = mm::RotationFromAngles<double>(p.rotation_rad);
    model_view.topRightCorner<3, 1>() = p.translation_mm;
    glLoadMatrixd(model_view.data());  // column-major, as OpenGL expects
    glEnableClientState(GL_VERTEX_ARRAY);
    glEnableClientState(GL_NORMAL_ARRAY);
    glEnableClientState(GL_COLOR_ARRAY);
    ok = true;
  }
  ~OsMesa() {
    if (context != nullptr) OSMesaDestroyContext(context);
  }
  void Draw() {
    const Scene& s = BenchScene();
    glClear(GL_COLOR_BUFFER_BIT | GL_DEPTH_BUFFER_BIT);
    glVertexPointer(3, GL_FLOAT, 0, s.vertices.data());
    glNormalPointer(GL_FLOAT, 0, normals.data());
    glColorPointer(3, GL_FLOAT, 0, s.albedo.data());
    glDrawElements(GL_TRIANGLES, static_cast<GLsizei>(s.triangles.size()), GL_UNSIGNED_INT, s.triangles.data());
    glFinish();
  }
};

OsMesa& GetOsMesa() {
  static OsMesa instance;
  return instance;
}

void BM_OSMesa(benchmark::State& state) {
  OsMesa& gl = GetOsMesa();
  if (!gl.ok) {
    state.SkipWithError("OSMesa context creation failed");
    return;
  }
  for (auto _ : state) {
    gl.Draw();
    benchmark::DoNotOptimize(gl.buffer.data());
  }
}
BENCHMARK(BM_OSMesa)->Unit(benchmark::kMillisecond);
#endif

// eq. (5) for a 50k-vertex model with 80 shape, 80 colour and 30 expression components, and for the 300
// vertices a fitting iteration uses.
const mm::MorphableModel& BenchModel() {
  static const mm::MorphableModel model = [] {
    const Scene& s = BenchScene();
    mm::ModelFile f;
    std::mt19937 rng(1);
    std::normal_distribution<float> normal;
    auto block = [&](const Eigen::Matrix3Xf& mean, int k) {
      mm::PcaBlock b;
      b.mean = Eigen::Map<const Eigen::VectorXf>(mean.data(), mean.size());
      b.basis.resize(mean.size(), k);
      for (Eigen::Index i = 0; i < b.basis.size(); ++i) b.basis.data()[i] = 0.01f * normal(rng);
      b.variance = Eigen::VectorXf::Ones(k);
      b.points = s.vertices;
      b.cells = s.triangles;
      return b;
    };
    f.shape = block(s.vertices, 80);
    f.color = block(s.albedo, 80);
    f.expression = block(Eigen::Matrix3Xf::Zero(3, s.vertices.cols()), 30);
    return mm::MorphableModel(f, "benchmark model");
  }();
  return model;
}

void BM_Instance(benchmark::State& state) {
  const mm::MorphableModel& model = BenchModel();
  const mm::Coefficients c = model.RandomCoefficients(1);
  mm::Instance instance;
  for (auto _ : state) {
    model.ComputeInstance(c, &instance);
    benchmark::DoNotOptimize(instance.vertices.data());
  }
}
BENCHMARK(BM_Instance)->Unit(benchmark::kMillisecond);

void BM_InstanceSubset300(benchmark::State& state) {
  const mm::MorphableModel& model = BenchModel();
  const mm::Coefficients c = model.RandomCoefficients(1);
  std::vector<int> ids(300);
  for (int i = 0; i < 300; ++i) ids[i] = (i * 7919) % model.num_vertices();
  for (auto _ : state) {
    const mm::InstanceSubset sub = model.ComputeInstanceSubset(c, ids);
    benchmark::DoNotOptimize(sub.vertices.data());
  }
}
BENCHMARK(BM_InstanceSubset300)->Unit(benchmark::kMicrosecond);

void BM_PixelDerivatives(benchmark::State& state) {
  const mm::MorphableModel& model = BenchModel();
  const mm::Coefficients c = model.RandomCoefficients(1);
  const Scene& s = BenchScene();
  mm::Renderer renderer;
  mm::RenderedImage image;
  const mm::Instance inst = model.ComputeInstance(c);
  renderer.Render(inst.vertices, inst.albedo, model.triangles(), {}, s.params, Options(false, 1), &image);
  std::vector<int> pixels;
  for (int i = 0; i < kWidth * kHeight && pixels.size() < 100; i += 997) {
    if (image.triangle[i] >= 0) pixels.push_back(i);
  }
  for (auto _ : state) {
    for (int i : pixels) {
      const mm::PixelColorJacobian j =
          mm::PixelColorDerivatives(model, c, s.params, kWidth, kHeight, i % kWidth, i / kWidth, image.triangle[i]);
      benchmark::DoNotOptimize(j.d_shape.data());
    }
  }
  state.counters["pixels"] = static_cast<double>(pixels.size());
}
BENCHMARK(BM_PixelDerivatives)->Unit(benchmark::kMillisecond);

// Medians of `runs` calls: wall-clock and CPU time of the calling thread (both renderers run entirely in
// it: ours is single-threaded, llvmpipe has LP_NUM_THREADS=0). CPU time is the fair figure on a shared
// machine, where wall time includes waiting for the core.
struct Timing {
  double wall_ms, cpu_ms;
};

double ThreadCpuMs() {
  timespec ts{};
  clock_gettime(CLOCK_THREAD_CPUTIME_ID, &ts);
  return 1e3 * static_cast<double>(ts.tv_sec) + 1e-6 * static_cast<double>(ts.tv_nsec);
}

Timing Median(const std::function<void()>& f, int runs) {
  std::vector<double> wall, cpu;
  for (int i = 0; i < runs; ++i) {
    const auto t0 = std::chrono::steady_clock::now();
    const double c0 = ThreadCpuMs();
    f();
    cpu.push_back(ThreadCpuMs() - c0);
    wall.push_back(std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t0).count());
  }
  std::sort(wall.begin(), wall.end());
  std::sort(cpu.begin(), cpu.end());
  return {wall[wall.size() / 2], cpu[cpu.size() / 2]};
}

// The side-by-side summary: medians of 100 frames each, the ratio, and how far the two images' face masks
// agree (they rasterize the same mesh with the same camera).
void Summary() {
  const Scene& s = BenchScene();
  mm::Renderer renderer;
  mm::RenderedImage image;
  const mm::RenderOptions options = Options(false, 1);
  const Timing ours =
      Median([&] { renderer.Render(s.vertices, s.albedo, s.triangles, {}, s.params, options, &image); }, 100);
  std::printf("\nsummary: %d x %d, %ld vertices, %ld triangles\n", kWidth, kHeight,
              static_cast<long>(s.vertices.cols()), static_cast<long>(s.triangles.cols()));
  std::printf("  ours:   %.3f ms CPU, %.3f ms wall per image (medians of 100)\n", ours.cpu_ms, ours.wall_ms);
#ifdef MM_HAVE_OSMESA
  OsMesa& gl = GetOsMesa();
  if (!gl.ok) {
    std::printf("  OSMesa: skipped (context creation failed)\n");
    return;
  }
  const Timing mesa = Median([&] { gl.Draw(); }, 100);
  std::printf("  OSMesa: %.3f ms CPU, %.3f ms wall per image (medians of 100; GL_RENDERER \"%s\", LP_NUM_THREADS=%s)\n",
              mesa.cpu_ms, mesa.wall_ms, reinterpret_cast<const char*>(glGetString(GL_RENDERER)),
              std::getenv("LP_NUM_THREADS") ? std::getenv("LP_NUM_THREADS") : "(unset)");
  std::printf("  ratio OSMesa / ours: %.2f (CPU), %.2f (wall)\n", mesa.cpu_ms / ours.cpu_ms,
              mesa.wall_ms / ours.wall_ms);
  // OpenGL rows start at the bottom.
  long agree = 0, covered_ours = 0, covered_gl = 0;
  for (int y = 0; y < kHeight; ++y) {
    for (int x = 0; x < kWidth; ++x) {
      const unsigned char* px = &gl.buffer[4 * (static_cast<std::size_t>(kHeight - 1 - y) * kWidth + x)];
      const bool g = px[0] + px[1] + px[2] > 0;
      const bool o = image.mask[static_cast<std::size_t>(y) * kWidth + x] != 0;
      agree += g == o;
      covered_ours += o;
      covered_gl += g;
    }
  }
  std::printf("  face pixels: ours %ld, OSMesa %ld; masks agree on %.3f%% of the image\n", covered_ours, covered_gl,
              100.0 * agree / (kWidth * kHeight));
#else
  std::printf("  OSMesa: skipped (not found at build time; install libosmesa6-dev and re-run cmake)\n");
#endif
}

}  // namespace

int main(int argc, char** argv) {
  setenv("LP_NUM_THREADS", "0", 0);  // llvmpipe: rasterize in the calling thread (one core)
  benchmark::Initialize(&argc, argv);
  if (benchmark::ReportUnrecognizedArguments(argc, argv)) return 1;
  benchmark::RunSpecifiedBenchmarks();
  benchmark::Shutdown();
  Summary();
  return 0;
}
