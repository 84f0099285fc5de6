// Core pieces of the formats library: errors, content hashes, atomic writes, HDF5 access, schema extents.
#include <gtest/gtest.h>
#include <sys/stat.h>
#include <unistd.h>

#include <cstdio>
#include <filesystem>
#include <fstream>

#include "formats/atomic_file.h"
#include "formats/error.h"
#include "formats/hdf5_io.h"
#include "formats/schema.h"
#include "formats/sha256.h"
#include "tests/formats/test_util.h"

namespace mm {
namespace {

TEST(Sha256, MatchesFips180Examples) {
  // FIPS 180-4 / NIST CSRC example values.
  EXPECT_EQ(Sha256Hex(""), "e3b0c44298fc1c149afbf4c8996fb92427ae41e4649b934ca495991b7852b855");
  EXPECT_EQ(Sha256Hex("abc"), "ba7816bf8f01cfea414140de5dae2223b00361a396177a9cb410ff61f20015ad");
  EXPECT_EQ(Sha256Hex("abcdbcdecdefdefgefghfghighijhijkijkljklmklmnlmnomnopnopq"),
            "248d6a61d20638b8e5c026930c3e6039a33ce45964ff2167f6ecedd419db06c1");
}

TEST(Sha256, StreamingEqualsOneShot) {
  std::string data;
  for (int i = 0; i < 200000; ++i) data.push_back(static_cast<char>((i * 7919) & 0xff));
  Sha256 h;
  for (size_t pos = 0; pos < data.size(); pos += 333)
    h.Update(data.data() + pos, std::min<size_t>(333, data.size() - pos));
  EXPECT_EQ(h.HexDigest(), Sha256Hex(data));
  const std::string path = testing::TempPath("sha.bin");
  WriteFileAtomically(path, data);
  EXPECT_EQ(Sha256FileHex(path), Sha256Hex(data));
}

TEST(FormatError, IsOneLineNamingFileItemExpectedFound) {
  const FormatError e("a/b.h5", "/shape/model/mean", "float32", "int32\nsecond line");
  EXPECT_EQ(std::string(e.what()), "a/b.h5: /shape/model/mean: expected float32, found int32 second line");
}

TEST(CheckReadableFile, RejectsMissingEmptyAndDirectory) {
  const std::string dir = testing::TempDir("readable");
  EXPECT_THROW(CheckReadableFile(dir + "/missing"), FormatError);
  EXPECT_THROW(CheckReadableFile(dir), FormatError);
  const std::string empty = dir + "/empty";
  std::ofstream(empty).close();
  try {
    CheckReadableFile(empty);
    FAIL();
  } catch (const FormatError& e) {
    EXPECT_NE(std::string(e.what()).find("empty"), std::string::npos);
  }
}

TEST(AtomicFile, ReplacesTargetOnlyOnCommit) {
  const std::string dir = testing::TempDir("atomic");
  const std::string target = dir + "/out.bin";
  WriteFileAtomically(target, "old");
  {
    AtomicFile file(target);
    std::ofstream(file.temp_path()) << "new but abandoned";
    // Destroyed without Commit(): the target keeps its old content and the temporary file is removed.
  }
  EXPECT_EQ(ReadFileBytes(target), "old");
  int entries = 0;
  for (const auto& e : std::filesystem::directory_iterator(dir)) entries += e.is_regular_file();
  EXPECT_EQ(entries, 1);
  WriteFileAtomically(target, "new");
  EXPECT_EQ(ReadFileBytes(target), "new");
  EXPECT_THROW(WriteFileAtomically(dir, "x"), FormatError);                     // a directory
  EXPECT_THROW(WriteFileAtomically(dir + "/no/such/dir/f", "x"), FormatError);  // no directory
}

TEST(Hdf5, RoundTripsNumbersStringsAndAttributes) {
  const std::string path = testing::TempPath("roundtrip.h5");
  {
    AtomicFile out(path);
    h5::File f = h5::File::Create(out.temp_path(), path);
    const float m[6] = {1, 2, 3, 4, 5, 6};
    f.WriteFloat32("/a/b/m", m, {2, 3});
    const std::uint32_t c[3] = {7, 8, 9};
    f.WriteUInt32("/a/c", c, {3});
    f.WriteInt32Scalar("/v", 4);
    f.WriteString("/s1", "one-element");
    f.WriteString("/s0", "scalar", false);
    f.WriteStrings("/list", {"aa", "", "ccc"});
    f.WriteStringAttribute("/a", "name", "value");
    f.WriteNumberAttribute("/a", "num", 2.5);
    f.Close();
    out.Commit();
  }
  const h5::File f = h5::File::OpenRead(path);
  h5::DatasetInfo info;
  EXPECT_EQ(f.ReadFloat32("/a/b/m", &info), (std::vector<float>{1, 2, 3, 4, 5, 6}));
  EXPECT_EQ(info.dtype, h5::DType::kFloat32);
  EXPECT_EQ(info.ShapeString(), "[2, 3]");
  EXPECT_EQ(f.Info("/a/c").dtype, h5::DType::kUInt32);
  EXPECT_EQ(f.ReadInt64("/a/c"), (std::vector<std::int64_t>{7, 8, 9}));
  EXPECT_EQ(f.ReadIntScalar("/v"), 4);
  EXPECT_TRUE(f.Info("/v").scalar);
  EXPECT_EQ(f.ReadString("/s1"), "one-element");
  EXPECT_EQ(f.ReadString("/s0"), "scalar");
  EXPECT_EQ(f.ReadStrings("/list"), (std::vector<std::string>{"aa", "", "ccc"}));
  EXPECT_EQ(f.ReadStringAttribute("/a", "name"), "value");
  EXPECT_DOUBLE_EQ(f.ReadNumberAttribute("/a", "num"), 2.5);
  EXPECT_FALSE(f.Exists("/a/missing/deeper"));
  EXPECT_THROW(f.ReadFloat32("/a/missing"), FormatError);
  EXPECT_THROW(f.ReadFloat32("/a"), FormatError);  // a group
}

TEST(Hdf5, RejectsNonHdf5AndTruncatedFiles) {
  const std::string dir = testing::TempDir("h5bad");
  WriteFileAtomically(dir + "/random.h5", std::string(4096, '\x5a'));
  EXPECT_THROW(h5::File::OpenRead(dir + "/random.h5"), FormatError);
  const std::string good = dir + "/good.h5";
  {
    AtomicFile out(good);
    h5::File f = h5::File::Create(out.temp_path(), good);
    std::vector<float> big(50000, 1.5f);
    f.WriteFloat32("/x", big.data(), {50000});
    f.Close();
    out.Commit();
  }
  const std::string bytes = ReadFileBytes(good);
  for (size_t cut : {size_t{8}, size_t{100}, size_t{1000}, bytes.size() / 2, bytes.size() - 10}) {
    const std::string path = dir + "/cut" + std::to_string(cut) + ".h5";
    WriteFileAtomically(path, bytes.substr(0, cut));
    // Either the open fails or reading the data fails: never a crash, never silently wrong numbers.
    EXPECT_THROW(
        {
          const h5::File f = h5::File::OpenRead(path);
          f.ReadFloat32("/x");
        },
        FormatError)
        << "cut at " << cut;
  }
}

TEST(Schema, ExtentsBindSymbolsConsistently) {
  SchemaDims dims;
  EXPECT_TRUE(MatchExtent("3*N", 75, &dims));
  EXPECT_EQ(dims["N"], 25);
  EXPECT_TRUE(MatchExtent("N", 25, &dims));
  EXPECT_FALSE(MatchExtent("N", 26, &dims));
  EXPECT_FALSE(MatchExtent("3*M", 76, &dims));
  EXPECT_TRUE(MatchExtent(68, 68, &dims));
  EXPECT_FALSE(MatchExtent(68, 67, &dims));
  EXPECT_TRUE(MatchExtent("*", 12345, &dims));
}

TEST(Schema, EveryEmbeddedSchemaNamesItsFormatAndVersion) {
  ASSERT_FALSE(EmbeddedSchemaNames().empty());
  for (const std::string& name : EmbeddedSchemaNames()) {
    const nlohmann::json& s = EmbeddedSchema(name);
    EXPECT_TRUE(s.contains("format")) << name;
    EXPECT_TRUE(s.contains("version")) << name;
  }
}

}  // namespace
}  // namespace mm
