// Resampling (runtime/speech/audio.h): a sine keeps its frequency and amplitude across rates, a tone above
// the new Nyquist frequency is removed, lengths and bad rates.
#include "runtime/speech/audio.h"

#include <gtest/gtest.h>

#include <cmath>
#include <complex>

#include "formats/error.h"

namespace mm {
namespace {

Audio Sine(int rate_hz, double frequency_hz, double amplitude, double seconds) {
  Audio a;
  a.sample_rate_hz = rate_hz;
  const auto n = static_cast<std::size_t>(seconds * rate_hz);
  for (std::size_t i = 0; i < n; ++i) {
    a.samples.push_back(static_cast<float>(amplitude * std::sin(2 * M_PI * frequency_hz * i / rate_hz)));
  }
  return a;
}

// Amplitude of the component at `frequency_hz` over the middle half of the signal (away from the ends).
double AmplitudeAt(const Audio& a, double frequency_hz) {
  const std::size_t first = a.samples.size() / 4, last = 3 * a.samples.size() / 4;
  std::complex<double> sum = 0;
  for (std::size_t i = first; i < last; ++i) {
    sum += static_cast<double>(a.samples[i]) * std::polar(1.0, -2 * M_PI * frequency_hz * i / a.sample_rate_hz);
  }
  return 2 * std::abs(sum) / static_cast<double>(last - first);
}

// The frequency of the strongest component, by zero crossings over the middle half.
double ZeroCrossingFrequency(const Audio& a) {
  const std::size_t first = a.samples.size() / 4, last = 3 * a.samples.size() / 4;
  int crossings = 0;
  double first_at = -1, last_at = -1;
  for (std::size_t i = first; i + 1 < last; ++i) {
    if ((a.samples[i] < 0) != (a.samples[i + 1] < 0)) {
      const double at = i + a.samples[i] / (a.samples[i] - a.samples[i + 1]);  // linear interpolation
      if (first_at < 0) first_at = at;
      last_at = at;
      ++crossings;
    }
  }
  return (crossings - 1) / 2.0 / ((last_at - first_at) / a.sample_rate_hz);
}

TEST(Resample, SineKeepsFrequencyAndAmplitude) {
  struct Case {
    int from_hz, to_hz;
    double tone_hz;
  };
  for (const Case c : {Case{22050, 16000, 440}, Case{22050, 16000, 3000}, Case{16000, 44100, 1000},
                       Case{48000, 16000, 6500}, Case{8000, 22050, 200}}) {
    const Audio in = Sine(c.from_hz, c.tone_hz, 0.7, 1.0);
    const Audio out = Resample(in, c.to_hz);
    EXPECT_EQ(out.sample_rate_hz, c.to_hz);
    EXPECT_EQ(out.samples.size(),
              static_cast<std::size_t>(std::llround(in.samples.size() * double(c.to_hz) / c.from_hz)));
    EXPECT_NEAR(ZeroCrossingFrequency(out), c.tone_hz, 1e-3 * c.tone_hz) << c.from_hz << " -> " << c.to_hz;
    // Pass band flat to 0.1 % (the tones are below 0.85 x the lower Nyquist frequency).
    EXPECT_NEAR(AmplitudeAt(out, c.tone_hz), 0.7, 0.7e-3) << c.from_hz << " -> " << c.to_hz << " at " << c.tone_hz;
  }
}

TEST(Resample, RemovesWhatTheNewRateCannotHold) {
  // 9 kHz cannot exist at 16 kHz: it would alias to 7 kHz. The low-pass removes it (stop band < -80 dB).
  const Audio in = Sine(44100, 9000, 0.5, 1.0);
  const Audio out = Resample(in, 16000);
  EXPECT_LT(AmplitudeAt(out, 7000), 0.5e-4);
  // Samples at an exact ratio are the same signal: 16 kHz -> 32 kHz -> 16 kHz returns the input.
  const Audio speech_band = Sine(16000, 1234, 0.5, 0.5);
  const Audio back = Resample(Resample(speech_band, 32000), 16000);
  ASSERT_EQ(back.samples.size(), speech_band.samples.size());
  double worst = 0;
  for (std::size_t i = 2000; i + 2000 < back.samples.size(); ++i) {
    worst = std::max(worst, std::abs(static_cast<double>(back.samples[i] - speech_band.samples[i])));
  }
  EXPECT_LT(worst, 1e-3);
}

TEST(Resample, SameRateEmptyAndBadRates) {
  const Audio in = Sine(16000, 100, 0.5, 0.01);
  EXPECT_EQ(Resample(in, 16000).samples, in.samples);
  EXPECT_TRUE(Resample(Audio{22050, {}}, 16000).samples.empty());
  EXPECT_THROW(Resample(in, 0), OptionsError);
  EXPECT_THROW(Resample(Audio{0, {0.0f}}, 16000), OptionsError);
  EXPECT_EQ(PeakOf(Audio{8000, {0.25f, -0.5f, 0.1f}}), 0.5);
}

}  // namespace
}  // namespace mm
