// The libFuzzer entry of one harness: MM_FUZZ_FUNCTION is set per executable by fuzz/CMakeLists.txt.
#include <cstddef>
#include <cstdint>

#include "fuzz/fuzz_targets.h"

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  return mm::fuzz::MM_FUZZ_FUNCTION(data, size);
}
