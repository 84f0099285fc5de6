// Audio helpers of the speech stage (seed paper section 4.2): the synthesiser speaks at 22.05 kHz, the
// aligner's acoustic model wants 16 kHz, recordings come at any rate.
#pragma once

#include "formats/wav.h"

namespace mm {

// Band-limited resampling to `rate_hz` (> 0): each output sample is the input convolved with a Kaiser-windowed
// sinc low-pass (cut-off 0.95 x the lower Nyquist frequency, 32 zero crossings each side, beta 9: stop band
// below -90 dB) at its exact position, normalised to unit DC gain. Linear phase: no delay, no pre-ringing
// asymmetry. The output has round(n x rate_hz / input rate) samples; the same rate returns a copy. Throws
// OptionsError for a rate <= 0 (either side).
Audio Resample(const Audio& audio, int rate_hz);

// Peak absolute sample value (0 for no samples).
double PeakOf(const Audio& audio);

}  // namespace mm
