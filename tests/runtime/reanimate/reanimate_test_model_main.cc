// Prints the path of the speech tests' model (reanimate_model.h), building it first when needed: the
// Python tests (tests/runtime/python/conftest.py) use the same model, built the same way, under the same lock.
#include <cstdio>
#include <filesystem>

#include "tests/runtime/reanimate/reanimate_model.h"

int main() {
  const std::string path = mm::testing::ReanimateTestModel();
  if (!std::filesystem::exists(path)) {
    std::fprintf(stderr, "reanimate_test_model: %s was not built\n", path.c_str());
    return 1;
  }
  std::printf("%s\n", path.c_str());
  return 0;
}
