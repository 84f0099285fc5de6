#include "runtime/speech/audio.h"

#include <algorithm>
#include <cmath>
#include <string>
#include <vector>

#include "formats/error.h"

namespace mm {

namespace {

constexpr int kZeroCrossings = 32;      // of the sinc, each side
constexpr int kTablePerCrossing = 512;  // kernel table resolution (linear interpolation between entries)
constexpr double kKaiserBeta = 9.0;
constexpr double kCutoffOfNyquist = 0.95;

// Modified Bessel function of the first kind, order 0 (power series; converges fast for the Kaiser window).
double BesselI0(double x) {
  double sum = 1, term = 1;
  const double q = x * x / 4;
  for (int k = 1; k < 64; ++k) {
    term *= q / (static_cast<double>(k) * k);
    sum += term;
    if (term < 1e-12 * sum) break;
  }
  return sum;
}

// The windowed sinc sinc(u) w(u / kZeroCrossings) for u = i / kTablePerCrossing, i = 0..kZeroCrossings x
// kTablePerCrossing (the kernel is symmetric).
const std::vector<double>& KernelTable() {
  static const std::vector<double> table = [] {
    const int n = kZeroCrossings * kTablePerCrossing;
    std::vector<double> t(n + 2, 0.0);
    const double norm = BesselI0(kKaiserBeta);
    for (int i = 0; i <= n; ++i) {
      const double u = static_cast<double>(i) / kTablePerCrossing;
      const double sinc = i == 0 ? 1.0 : std::sin(M_PI * u) / (M_PI * u);
      const double r = u / kZeroCrossings;
      t[i] = sinc * BesselI0(kKaiserBeta * std::sqrt(std::max(0.0, 1 - r * r))) / norm;
    }
    return t;  // t[n + 1] = 0 guards the interpolation at the very end
  }();
  return table;
}

double Kernel(double u) {  // u in zero crossings, any sign
  const std::vector<double>& t = KernelTable();
  const double x = std::abs(u) * kTablePerCrossing;
  const auto i = static_cast<std::size_t>(x);
  if (i >= t.size() - 1) return 0.0;
  const double f = x - static_cast<double>(i);
  return t[i] + f * (t[i + 1] - t[i]);
}

}  // namespace

Audio Resample(const Audio& audio, int rate_hz) {
  if (rate_hz <= 0) throw OptionsError("Resample: rate_hz = " + std::to_string(rate_hz) + ": must be > 0");
  if (audio.sample_rate_hz <= 0) {
    throw OptionsError("Resample: input sample_rate_hz = " + std::to_string(audio.sample_rate_hz) + ": must be > 0");
  }
  if (rate_hz == audio.sample_rate_hz) return audio;
  Audio out;
  out.sample_rate_hz = rate_hz;
  const double in_rate = audio.sample_rate_hz;
  const double step = in_rate / rate_hz;  // input samples per output sample
  const auto n_in = static_cast<long>(audio.samples.size());
  const auto n_out = static_cast<long>(std::llround(static_cast<double>(n_in) * rate_hz / in_rate));
  out.samples.resize(static_cast<std::size_t>(n_out));
  // Cut-off as a fraction of the input Nyquist frequency; the sinc's zero crossings are 1 / cutoff input
  // samples apart.
  const double cutoff = kCutoffOfNyquist * std::min(1.0, 1.0 / step);
  const double half_width = kZeroCrossings / cutoff;  // input samples
  for (long n = 0; n < n_out; ++n) {
    const double x = static_cast<double>(n) * step;  // the output sample's position in input samples
    const long first = std::max(0L, static_cast<long>(std::ceil(x - half_width)));
    const long last = std::min(n_in - 1, static_cast<long>(std::floor(x + half_width)));
    double sum = 0, weight = 0;
    for (long k = first; k <= last; ++k) {
      const double w = Kernel((x - static_cast<double>(k)) * cutoff);
      sum += w * audio.samples[static_cast<std::size_t>(k)];
      weight += w;
    }
    // Unit DC gain. Near the ends, where the kernel is cut off, this also avoids a fade.
    out.samples[static_cast<std::size_t>(n)] = weight > 1e-9 ? static_cast<float>(sum / weight) : 0.0f;
  }
  return out;
}

double PeakOf(const Audio& audio) {
  double peak = 0;
  for (const float v : audio.samples) peak = std::max(peak, static_cast<double>(std::abs(v)));
  return peak;
}

}  // namespace mm
