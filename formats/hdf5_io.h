// Thin, checked access to HDF5 files (C API) for the formats library. Every failure is a FormatError that
// names the file and the object; HDF5's own error printing is switched off.
#pragma once

#include <hdf5.h>

#include <cstdint>
#include <string>
#include <vector>

namespace mm::h5 {

// Limits against hostile files (docs/THREAT_MODEL.md): checked before anything is allocated or read.
inline constexpr std::int64_t kMaxReadBytes = std::int64_t{4} << 30;    // one dataset or attribute in memory
inline constexpr std::int64_t kMaxStringBytes = std::int64_t{1} << 20;  // one fixed-length string
// Stored data is at most the file's size, times this for filtered (compressed) datasets (deflate's best
// ratio is about 1032:1).
inline constexpr std::int64_t kMaxFilterRatio = 1100;

enum class DType {
  kFloat32,
  kFloat64,
  kInt8,
  kUInt8,
  kInt16,
  kUInt16,
  kInt32,
  kUInt32,
  kInt64,
  kUInt64,
  kString,
  kOther
};
std::string DTypeName(DType dtype);  // "float32", "uint32", "string", ...

struct DatasetInfo {
  DType dtype = DType::kOther;
  bool scalar = false;             // scalar dataspace (dims is then empty)
  std::vector<std::int64_t> dims;  // row-major extents
  std::int64_t ElementCount() const;
  std::string ShapeString() const;  // "scalar", "[75, 10]"
};

// Owns one hid_t and closes it with the right H5*close.
class Handle {
 public:
  Handle() = default;
  explicit Handle(hid_t id) : id_(id) {}
  ~Handle();
  Handle(Handle&& other) noexcept : id_(other.id_) { other.id_ = -1; }
  Handle& operator=(Handle&& other) noexcept;
  Handle(const Handle&) = delete;
  Handle& operator=(const Handle&) = delete;
  hid_t get() const { return id_; }
  bool valid() const { return id_ >= 0; }

 private:
  hid_t id_ = -1;
};

// True when the file starts with the HDF5 signature (at offset 0).
bool HasHdf5Signature(const std::string& path);

class File {
 public:
  // Opens read-only. Rejects missing, empty, directory, non-HDF5 and unreadable (e.g. truncated) files.
  static File OpenRead(const std::string& path);
  // Creates (truncates) a file for writing; used with AtomicFile::temp_path().
  static File Create(const std::string& path, const std::string& display_path);
  // Opens an existing file for editing in place (tests that corrupt or convert one item of a good file).
  static File OpenReadWrite(const std::string& path);

  const std::string& path() const { return display_path_; }
  hid_t id() const { return file_.get(); }

  // --- reading ---
  bool Exists(const std::string& object_path) const;  // any link on the way may be missing
  bool IsGroup(const std::string& object_path) const;
  bool IsDataset(const std::string& object_path) const;
  std::vector<std::string> Children(const std::string& group_path) const;
  DatasetInfo Info(const std::string& dataset_path) const;

  // Numeric reads convert to the requested type; the caller checks the stored dtype first if it matters.
  std::vector<float> ReadFloat32(const std::string& dataset_path, DatasetInfo* info = nullptr) const;
  std::vector<double> ReadFloat64(const std::string& dataset_path, DatasetInfo* info = nullptr) const;
  std::vector<std::int64_t> ReadInt64(const std::string& dataset_path, DatasetInfo* info = nullptr) const;
  std::int64_t ReadIntScalar(const std::string& dataset_path) const;  // scalar or [1]
  double ReadNumberScalar(const std::string& dataset_path) const;     // scalar or [1]
  // A string dataset: scalar or 1-element array, fixed or variable length.
  std::string ReadString(const std::string& dataset_path) const;
  std::vector<std::string> ReadStrings(const std::string& dataset_path) const;

  bool HasAttribute(const std::string& object_path, const std::string& name) const;
  DatasetInfo AttributeInfo(const std::string& object_path, const std::string& name) const;
  std::string ReadStringAttribute(const std::string& object_path, const std::string& name) const;
  double ReadNumberAttribute(const std::string& object_path, const std::string& name) const;

  // --- writing (parent groups are created as needed) ---
  void CreateGroup(const std::string& group_path);
  void WriteFloat32(const std::string& dataset_path, const float* data, const std::vector<std::int64_t>& dims);
  void WriteFloat64(const std::string& dataset_path, const double* data, const std::vector<std::int64_t>& dims);
  void WriteInt32(const std::string& dataset_path, const std::int32_t* data, const std::vector<std::int64_t>& dims);
  void WriteInt64(const std::string& dataset_path, const std::int64_t* data, const std::vector<std::int64_t>& dims);
  void WriteUInt32(const std::string& dataset_path, const std::uint32_t* data, const std::vector<std::int64_t>& dims);
  void WriteUInt8(const std::string& dataset_path, const std::uint8_t* data, const std::vector<std::int64_t>& dims);
  void WriteInt32Scalar(const std::string& dataset_path, std::int32_t value);
  // Fixed-length, null-terminated string; as a 1-element array (scalismo) or on a scalar dataspace (statismo).
  void WriteString(const std::string& dataset_path, const std::string& value, bool one_element_array = true);
  void WriteStrings(const std::string& dataset_path, const std::vector<std::string>& values);
  void WriteStringAttribute(const std::string& object_path, const std::string& name, const std::string& value,
                            bool one_element_array = true);
  void WriteNumberAttribute(const std::string& object_path, const std::string& name, double value);
  // Unlinks a dataset or group (with its members); an attribute. Throws when it does not exist.
  void Delete(const std::string& object_path);
  void DeleteAttribute(const std::string& object_path, const std::string& name);

  // Flushes and closes; further use throws. Errors at close are reported (a full disk shows here).
  void Close();

  // Rejects reading `info`'s elements of `type` (from `dataset`, or an attribute when -1) when they would
  // need more than kMaxReadBytes of memory (`memory_element_bytes` each; 0: the stored size) or more
  // storage than the file has.
  void CheckReadSize(const std::string& item, const DatasetInfo& info, hid_t type, hid_t dataset,
                     size_t memory_element_bytes) const;

  // A FormatError about `item` in this file.
  [[noreturn]] void Fail(const std::string& item, const std::string& expected, const std::string& found) const;

 private:
  File(Handle file, std::string display_path) : file_(std::move(file)), display_path_(std::move(display_path)) {}
  Handle OpenDataset(const std::string& dataset_path) const;
  void EnsureParents(const std::string& object_path);
  void WriteNumeric(const std::string& dataset_path, hid_t mem_type, hid_t file_type, const void* data,
                    const std::vector<std::int64_t>& dims);
  Handle file_;
  std::string display_path_;
  std::int64_t file_bytes_ = 0;  // the file's size when opened for reading (0: not checked)
};

}  // namespace mm::h5
