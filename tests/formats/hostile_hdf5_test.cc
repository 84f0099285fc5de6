// HDF5 files damaged by a hostile user (tests/data/bad-inputs, found by mutation fuzzing): every one is
// rejected with one line naming the file and the item, before HDF5 converts or we allocate anything.
#include <gtest/gtest.h>
#include <sys/resource.h>

#include "formats/fit_file.h"
#include "formats/hdf5_io.h"
#include "formats/model_file.h"
#include "tests/formats/test_util.h"

namespace mm {
namespace {

using testing::ExpectFormatError;
// The damaged files kept as regression inputs (tests/data/bad-inputs, not data-samples: they are invalid).
std::string BadInput(const std::string& name) { return std::string(MM_SOURCE_ROOT) + "/tests/data/bad-inputs/" + name; }

// Peak resident memory of this process so far, in MiB (each test runs in its own process under ctest).
double PeakResidentMiB() {
  rusage usage{};
  getrusage(RUSAGE_SELF, &usage);
  return static_cast<double>(usage.ru_maxrss) / 1024.0;
}

// An int32 whose precision field is 0 crashed HDF5 1.10's conversion inside H5Dread (SIGBUS, exit 135).
TEST(HostileHdf5Test, IntegerWithPrecisionZeroInAFitFileIsRejected) {
  const std::string path = BadInput("fit-int-precision-0.h5");
  ExpectFormatError([&] { ReadFitFile(path); }, path, "minorVersion", "unsupported");
}

TEST(HostileHdf5Test, IntegerWithPrecisionZeroInAModelFileIsRejected) {
  const std::string path = BadInput("model-int-precision-0.h5");
  ExpectFormatError([&] { ReadModelFile(path); }, path, "", "unsupported");
}

TEST(HostileHdf5Test, NonStandardIntegerIsClassifiedAsUnsupported) {
  const std::string path = BadInput("fit-int-precision-0.h5");
  const h5::File file = h5::File::OpenRead(path);
  EXPECT_EQ(file.Info("/version/minorVersion").dtype, h5::DType::kOther);
  EXPECT_EQ(file.Info("/version/majorVersion").dtype, h5::DType::kInt32);
}

// A 50 KB file whose fixed-length string claims 2.7 GB made the reader allocate it (5 GB resident).
TEST(HostileHdf5Test, StringLongerThanTheFileIsRejectedWithoutAllocatingIt) {
  const std::string path = BadInput("model-string-size-2.7GB.h5");
  const double before_mib = PeakResidentMiB();
  ExpectFormatError([&] { ReadModelFile(path); }, path, "", "");
  EXPECT_LT(PeakResidentMiB() - before_mib, 64.0) << "MiB allocated while rejecting a 50 KB file";
}

// The size check itself: a dataset needing more storage than the file holds is refused by name.
TEST(HostileHdf5Test, DatasetLargerThanTheFileIsRejected) {
  const std::string path = BadInput("model-string-size-2.7GB.h5");
  const h5::File file = h5::File::OpenRead(path);
  const std::string item = "/color/modelinfo/build-time";
  ASSERT_TRUE(file.IsDataset(item));
  ExpectFormatError([&] { file.ReadString(item); }, path, item, "");
}

TEST(HostileHdf5Test, ElementCountSaturatesInsteadOfOverflowing) {
  h5::DatasetInfo info;
  info.dims = {std::int64_t{1} << 40, std::int64_t{1} << 40};
  EXPECT_EQ(info.ElementCount(), std::numeric_limits<std::int64_t>::max());
}

}  // namespace
}  // namespace mm
