// Correspondence speed (issue: dense 3D correspondence): one 512 x 512 scan matched to the reference on
// one core, per stage, and the peak memory. The scans come from the synthetic scanner (two expression scans
// of the default dataset), made once before timing.
#include <benchmark/benchmark.h>
#include <sys/resource.h>

#include <cstdio>

#include "builder/correspondence/baselines/peer_flow.h"
#include "builder/correspondence/correspondence.h"
#include "builder/synth/synth.h"

namespace mm {
namespace {

const SynthScan& Scan(const std::string& name) {
  static std::map<std::string, SynthScan> cache;
  auto it = cache.find(name);
  if (it != cache.end()) return it->second;
  SynthOptions options;
  options.identities = 0;
  for (const SynthScanSpec& spec : PlanDataset(options)) {
    if (spec.name == name) return cache[name] = SynthesizeScan(spec, options);
  }
  throw std::runtime_error("no scan " + name);
}

const CylindricalScan& Reference() { return Scan("expressions/open-2").result.scan; }
const CylindricalScan& Target() { return Scan("expressions/sil").result.scan; }

void BM_ScanFlow512(benchmark::State& state) {
  const CylindricalScan& ref = Reference();
  const CylindricalScan& tgt = Target();
  for (auto _ : state) benchmark::DoNotOptimize(ComputeScanFlow(ref, tgt));
}
BENCHMARK(BM_ScanFlow512)->Unit(benchmark::kMillisecond);

// The peers on the same pair, for the side-by-side time (accuracy: tests/builder/correspondence/peer_flow_test.cc).
void BM_DisFlow512(benchmark::State& state) {
  const CylindricalScan& ref = Reference();
  const CylindricalScan& tgt = Target();
  for (auto _ : state) benchmark::DoNotOptimize(ComputePeerFlow(ref, tgt, PeerFlowOptions::Dis()));
}
BENCHMARK(BM_DisFlow512)->Unit(benchmark::kMillisecond);

void BM_FarnebackFlow512(benchmark::State& state) {
  const CylindricalScan& ref = Reference();
  const CylindricalScan& tgt = Target();
  for (auto _ : state) benchmark::DoNotOptimize(ComputePeerFlow(ref, tgt, PeerFlowOptions::Farneback()));
}
BENCHMARK(BM_FarnebackFlow512)->Unit(benchmark::kMillisecond);

void BM_ReferenceMesh(benchmark::State& state) {
  const CylindricalScan& ref = Reference();
  for (auto _ : state) benchmark::DoNotOptimize(MakeReferenceMesh(ref));
}
BENCHMARK(BM_ReferenceMesh)->Unit(benchmark::kMillisecond);

void BM_SampleFaceVectors(benchmark::State& state) {
  const CylindricalScan& ref = Reference();
  const CylindricalScan& tgt = Target();
  const ReferenceMesh mesh = MakeReferenceMesh(ref);
  const ScanFlow flow = ComputeScanFlow(ref, tgt);
  for (auto _ : state) benchmark::DoNotOptimize(SampleFaceVectors(mesh, tgt, flow));
}
BENCHMARK(BM_SampleFaceVectors)->Unit(benchmark::kMillisecond);

// One scan matched directly: flow + sampling of the reference vertices (the per-scan cost of batch 1).
void BM_MatchDirect512(benchmark::State& state) {
  const CylindricalScan& ref = Reference();
  const CylindricalScan& tgt = Target();
  const ReferenceMesh mesh = MakeReferenceMesh(ref);
  for (auto _ : state) benchmark::DoNotOptimize(MatchDirect(mesh, ref, tgt));
}
BENCHMARK(BM_MatchDirect512)->Unit(benchmark::kMillisecond);

// One scan matched by bootstrapping (BootstrapOptions defaults: the combination fitted to the scan image,
// then the flow from the reference started at the combination's mapping) from a small linear space.
void BM_MatchBootstrapped512(benchmark::State& state) {
  const CylindricalScan& ref = Reference();
  const ReferenceMesh mesh = MakeReferenceMesh(ref);
  std::vector<ScanMatch> matches;
  for (const char* name : {"expressions/sil", "expressions/open-1", "expressions/open-3"}) {
    matches.push_back(MatchDirect(mesh, ref, Scan(name).result.scan));
  }
  std::vector<const FaceVectors*> samples;
  samples.reserve(matches.size());
  for (const ScanMatch& m : matches) samples.push_back(&m.vectors);
  const LinearFaceSpace space = BuildLinearSpace(samples);
  const CylindricalScan& far = Scan("expressions/open-8").result.scan;
  BootstrapStats stats;
  for (auto _ : state) benchmark::DoNotOptimize(MatchBootstrapped(mesh, ref, space, far, {}, &stats));
  // The stages of the last iteration, ms: per round the approximation (the image fit of the combination to
  // the scan, then the rendering or the initial flow from it), the flow, the sampling and refit.
  for (size_t r = 0; r < stats.flow_seconds.size(); ++r) {
    const std::string round = "r" + std::to_string(r) + "_";
    state.counters[round + "approx_ms"] = 1e3 * stats.approximation_seconds[r];
    state.counters[round + "flow_ms"] = 1e3 * stats.flow_seconds[r];
    if (r < stats.fit_seconds.size()) state.counters[round + "fit_ms"] = 1e3 * stats.fit_seconds[r];
    if (r < stats.image_fits.size()) state.counters[round + "image_fit_ms"] = 1e3 * stats.image_fits[r].seconds;
  }
}
BENCHMARK(BM_MatchBootstrapped512)->Unit(benchmark::kMillisecond);

}  // namespace
}  // namespace mm

int main(int argc, char** argv) {
  benchmark::Initialize(&argc, argv);
  benchmark::RunSpecifiedBenchmarks();
  rusage usage{};
  getrusage(RUSAGE_SELF, &usage);
  std::printf("peak resident memory: %.1f MB\n", static_cast<double>(usage.ru_maxrss) / 1024.0);
  benchmark::Shutdown();
  return 0;
}
