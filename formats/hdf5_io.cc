#include "formats/hdf5_io.h"

#include <cstring>
#include <filesystem>
#include <fstream>
#include <limits>
#include <sstream>

#include "formats/error.h"

namespace mm::h5 {

namespace {

// HDF5 prints its error stack to stderr by default; we report our own one-line errors instead.
void SilenceHdf5() {
  static const bool silenced = [] {
    H5Eset_auto2(H5E_DEFAULT, nullptr, nullptr);
    return true;
  }();
  (void)silenced;
}

// The datatypes the readers accept: the standard little- and big-endian IEEE floats and two's-complement or
// unsigned integers, compared in every property (precision, offset, padding, byte order, sign), and strings
// of a sane fixed length or of variable length. Anything else is kOther and never reaches H5Dread: a hostile
// file's int32 with precision 0 crashed HDF5 1.10's conversion (SIGBUS in H5T__bit_copy).
DType ClassifyType(hid_t type) {
  struct Standard {
    hid_t le, be;
    DType dtype;
  };
  const Standard kStandard[] = {
      {H5T_IEEE_F32LE, H5T_IEEE_F32BE, DType::kFloat32}, {H5T_IEEE_F64LE, H5T_IEEE_F64BE, DType::kFloat64},
      {H5T_STD_I8LE, H5T_STD_I8BE, DType::kInt8},        {H5T_STD_U8LE, H5T_STD_U8BE, DType::kUInt8},
      {H5T_STD_I16LE, H5T_STD_I16BE, DType::kInt16},     {H5T_STD_U16LE, H5T_STD_U16BE, DType::kUInt16},
      {H5T_STD_I32LE, H5T_STD_I32BE, DType::kInt32},     {H5T_STD_U32LE, H5T_STD_U32BE, DType::kUInt32},
      {H5T_STD_I64LE, H5T_STD_I64BE, DType::kInt64},     {H5T_STD_U64LE, H5T_STD_U64BE, DType::kUInt64},
  };
  const H5T_class_t cls = H5Tget_class(type);
  if (cls == H5T_STRING) {
    if (H5Tis_variable_str(type) > 0) return DType::kString;
    const size_t size = H5Tget_size(type);
    return size >= 1 && size <= static_cast<size_t>(kMaxStringBytes) ? DType::kString : DType::kOther;
  }
  if (cls != H5T_FLOAT && cls != H5T_INTEGER) return DType::kOther;
  for (const Standard& standard : kStandard) {
    if (H5Tequal(type, standard.le) > 0 || H5Tequal(type, standard.be) > 0) return standard.dtype;
  }
  return DType::kOther;
}

DatasetInfo InfoFrom(hid_t type, hid_t space) {
  DatasetInfo info;
  info.dtype = ClassifyType(type);
  const H5S_class_t cls = H5Sget_simple_extent_type(space);
  if (cls == H5S_SCALAR) {
    info.scalar = true;
    return info;
  }
  const int rank = H5Sget_simple_extent_ndims(space);
  if (rank > 0) {
    std::vector<hsize_t> dims(static_cast<size_t>(rank));
    H5Sget_simple_extent_dims(space, dims.data(), nullptr);
    for (hsize_t d : dims) info.dims.push_back(static_cast<std::int64_t>(d));
  }
  return info;
}

std::vector<std::string> SplitPath(const std::string& path) {
  std::vector<std::string> parts;
  std::string part;
  std::istringstream ss(path);
  while (std::getline(ss, part, '/')) {
    if (!part.empty()) parts.push_back(part);
  }
  return parts;
}

// Reads strings (fixed or variable length) from a dataset or attribute.
template <typename ReadFn>
std::vector<std::string> ReadStringValues(hid_t type, std::int64_t count, ReadFn read) {
  std::vector<std::string> out;
  if (H5Tis_variable_str(type) > 0) {
    std::vector<char*> ptrs(static_cast<size_t>(count), nullptr);
    Handle mem(H5Tcopy(H5T_C_S1));
    H5Tset_size(mem.get(), H5T_VARIABLE);
    if (read(mem.get(), ptrs.data()) < 0) return {};
    for (char* p : ptrs) {
      out.emplace_back(p != nullptr ? p : "");
    }
    // Variable-length strings are allocated by the library.
    for (char* p : ptrs) H5free_memory(p);
    return out;
  }
  const size_t size = H5Tget_size(type);
  std::vector<char> buffer(static_cast<size_t>(count) * size + 1, '\0');
  Handle mem(H5Tcopy(H5T_C_S1));
  H5Tset_size(mem.get(), size);
  H5Tset_strpad(mem.get(), H5T_STR_NULLPAD);
  if (read(mem.get(), buffer.data()) < 0) return {};
  for (std::int64_t i = 0; i < count; ++i) {
    const char* start = buffer.data() + static_cast<size_t>(i) * size;
    out.emplace_back(start, strnlen(start, size));
  }
  return out;
}

}  // namespace

std::string DTypeName(DType dtype) {
  switch (dtype) {
    case DType::kFloat32:
      return "float32";
    case DType::kFloat64:
      return "float64";
    case DType::kInt8:
      return "int8";
    case DType::kUInt8:
      return "uint8";
    case DType::kInt16:
      return "int16";
    case DType::kUInt16:
      return "uint16";
    case DType::kInt32:
      return "int32";
    case DType::kUInt32:
      return "uint32";
    case DType::kInt64:
      return "int64";
    case DType::kUInt64:
      return "uint64";
    case DType::kString:
      return "string";
    case DType::kOther:
      return "an unsupported datatype (not a standard integer, IEEE float or string)";
  }
  return "?";
}

std::int64_t DatasetInfo::ElementCount() const {
  std::int64_t n = 1;
  for (std::int64_t d : dims) {
    if (d < 0 || __builtin_mul_overflow(n, d, &n)) return std::numeric_limits<std::int64_t>::max();
  }
  return n;
}

std::string DatasetInfo::ShapeString() const {
  if (scalar) return "scalar";
  std::string s = "[";
  for (size_t i = 0; i < dims.size(); ++i) s += (i ? ", " : "") + std::to_string(dims[i]);
  return s + "]";
}

Handle::~Handle() {
  if (id_ < 0) return;
  switch (H5Iget_type(id_)) {
    case H5I_FILE:
      H5Fclose(id_);
      break;
    case H5I_GROUP:
      H5Gclose(id_);
      break;
    case H5I_DATASET:
      H5Dclose(id_);
      break;
    case H5I_DATASPACE:
      H5Sclose(id_);
      break;
    case H5I_DATATYPE:
      H5Tclose(id_);
      break;
    case H5I_ATTR:
      H5Aclose(id_);
      break;
    case H5I_GENPROP_LST:
      H5Pclose(id_);
      break;
    default:
      break;
  }
}

Handle& Handle::operator=(Handle&& other) noexcept {
  if (this != &other) {
    Handle tmp(id_);
    id_ = other.id_;
    other.id_ = -1;
  }
  return *this;
}

bool HasHdf5Signature(const std::string& path) {
  static const unsigned char kSignature[8] = {0x89, 'H', 'D', 'F', '\r', '\n', 0x1a, '\n'};
  std::ifstream in(path, std::ios::binary);
  unsigned char head[8] = {};
  in.read(reinterpret_cast<char*>(head), 8);
  return in.gcount() == 8 && std::memcmp(head, kSignature, 8) == 0;
}

File File::OpenRead(const std::string& path) {
  SilenceHdf5();
  CheckReadableFile(path);
  if (!HasHdf5Signature(path)) {
    throw FormatError(path, "file signature", "an HDF5 file (bytes 89 48 44 46 0d 0a 1a 0a)", "other bytes");
  }
  Handle fapl(H5Pcreate(H5P_FILE_ACCESS));
  // A truncated file fails here (its end-of-file address lies beyond the file's size).
  Handle file(H5Fopen(path.c_str(), H5F_ACC_RDONLY, fapl.get()));
  if (!file.valid()) throw FormatError(path, "file", "a complete, readable HDF5 file", "a damaged or truncated file");
  File opened(std::move(file), path);
  std::error_code error;
  const std::uintmax_t bytes = std::filesystem::file_size(path, error);
  opened.file_bytes_ = error ? 0 : static_cast<std::int64_t>(bytes);
  return opened;
}

File File::Create(const std::string& path, const std::string& display_path) {
  SilenceHdf5();
  Handle file(H5Fcreate(path.c_str(), H5F_ACC_TRUNC, H5P_DEFAULT, H5P_DEFAULT));
  if (!file.valid()) throw FormatError(display_path, "file", "a writable HDF5 file", "HDF5 could not create it");
  return File(std::move(file), display_path);
}

File File::OpenReadWrite(const std::string& path) {
  SilenceHdf5();
  CheckReadableFile(path);
  Handle file(H5Fopen(path.c_str(), H5F_ACC_RDWR, H5P_DEFAULT));
  if (!file.valid()) throw FormatError(path, "file", "an HDF5 file that can be opened for writing", "HDF5 refused it");
  return File(std::move(file), path);
}

void File::Fail(const std::string& item, const std::string& expected, const std::string& found) const {
  throw FormatError(display_path_, item, expected, found);
}

void File::CheckReadSize(const std::string& item, const DatasetInfo& info, hid_t type, hid_t dataset,
                         size_t memory_element_bytes) const {
  const std::int64_t count = info.scalar ? 1 : info.ElementCount();
  // A variable-length string is a 16-byte heap reference in the dataset's storage.
  const bool variable = H5Tis_variable_str(type) > 0;
  const std::int64_t stored_element = variable ? 16 : static_cast<std::int64_t>(H5Tget_size(type));
  const std::int64_t memory_element =
      memory_element_bytes > 0 ? static_cast<std::int64_t>(memory_element_bytes) : stored_element;
  std::int64_t stored = 0, memory = 0;
  const bool overflow =
      __builtin_mul_overflow(count, stored_element, &stored) || __builtin_mul_overflow(count, memory_element, &memory);
  if (overflow || memory > kMaxReadBytes) {
    Fail(item, "at most " + std::to_string(kMaxReadBytes >> 20) + " MiB of data",
         info.ShapeString() + " of " + std::to_string(stored_element) + "-byte elements");
  }
  // Unless a filter (compression) stores it, the data lies in the file: it cannot be larger than the file.
  std::int64_t ratio = 1;
  if (dataset >= 0) {
    Handle dcpl(H5Dget_create_plist(dataset));
    if (dcpl.valid() && H5Pget_nfilters(dcpl.get()) > 0) ratio = kMaxFilterRatio;
  }
  std::int64_t bound = 0;
  if (file_bytes_ > 0 && !__builtin_mul_overflow(file_bytes_, ratio, &bound) && stored > bound) {
    Fail(item, "data that fits in the file (" + std::to_string(file_bytes_) + " bytes)",
         info.ShapeString() + " of " + std::to_string(stored_element) + "-byte elements (" + std::to_string(stored) +
             " bytes)");
  }
}

bool File::Exists(const std::string& object_path) const {
  if (!file_.valid()) return false;
  if (object_path == "/") return true;
  std::string prefix;
  for (const std::string& part : SplitPath(object_path)) {
    prefix += "/" + part;
    if (H5Lexists(file_.get(), prefix.c_str(), H5P_DEFAULT) <= 0) return false;
    if (H5Oexists_by_name(file_.get(), prefix.c_str(), H5P_DEFAULT) <= 0) return false;
  }
  return true;
}

bool File::IsGroup(const std::string& object_path) const {
  if (!Exists(object_path)) return false;
  H5O_info_t info;
  if (H5Oget_info_by_name(file_.get(), object_path.c_str(), &info, H5P_DEFAULT) < 0) return false;
  return info.type == H5O_TYPE_GROUP;
}

bool File::IsDataset(const std::string& object_path) const {
  if (!Exists(object_path)) return false;
  H5O_info_t info;
  if (H5Oget_info_by_name(file_.get(), object_path.c_str(), &info, H5P_DEFAULT) < 0) return false;
  return info.type == H5O_TYPE_DATASET;
}

std::vector<std::string> File::Children(const std::string& group_path) const {
  if (!IsGroup(group_path)) Fail(group_path, "a group", Exists(group_path) ? "a dataset" : "nothing (missing)");
  Handle group(H5Gopen2(file_.get(), group_path.c_str(), H5P_DEFAULT));
  H5G_info_t info;
  if (H5Gget_info(group.get(), &info) < 0) Fail(group_path, "a readable group", "an unreadable group");
  std::vector<std::string> names;
  for (hsize_t i = 0; i < info.nlinks; ++i) {
    const ssize_t len = H5Lget_name_by_idx(group.get(), ".", H5_INDEX_NAME, H5_ITER_INC, i, nullptr, 0, H5P_DEFAULT);
    if (len < 0) continue;
    std::string name(static_cast<size_t>(len) + 1, '\0');
    H5Lget_name_by_idx(group.get(), ".", H5_INDEX_NAME, H5_ITER_INC, i, name.data(), name.size(), H5P_DEFAULT);
    name.resize(static_cast<size_t>(len));
    names.push_back(name);
  }
  return names;
}

Handle File::OpenDataset(const std::string& dataset_path) const {
  if (!IsDataset(dataset_path)) {
    Fail(dataset_path, "a dataset", Exists(dataset_path) ? "a group" : "nothing (missing)");
  }
  Handle ds(H5Dopen2(file_.get(), dataset_path.c_str(), H5P_DEFAULT));
  if (!ds.valid()) Fail(dataset_path, "a readable dataset", "an unreadable dataset");
  return ds;
}

DatasetInfo File::Info(const std::string& dataset_path) const {
  Handle ds = OpenDataset(dataset_path);
  Handle type(H5Dget_type(ds.get()));
  Handle space(H5Dget_space(ds.get()));
  if (!type.valid() || !space.valid()) Fail(dataset_path, "a readable dataset", "an unreadable header");
  return InfoFrom(type.get(), space.get());
}

namespace {
template <typename T>
std::vector<T> ReadNumeric(const File& file, hid_t ds, const std::string& path, hid_t mem_type, DatasetInfo* out) {
  Handle type(H5Dget_type(ds));
  Handle space(H5Dget_space(ds));
  DatasetInfo info = InfoFrom(type.get(), space.get());
  if (info.dtype == DType::kString || info.dtype == DType::kOther) {
    file.Fail(path, "numbers", DTypeName(info.dtype));
  }
  file.CheckReadSize(path, info, type.get(), ds, sizeof(T));
  std::vector<T> values(static_cast<size_t>(info.ElementCount()));
  if (!values.empty() && H5Dread(ds, mem_type, H5S_ALL, H5S_ALL, H5P_DEFAULT, values.data()) < 0) {
    file.Fail(path, "readable data", "a read error (damaged or truncated file)");
  }
  if (out != nullptr) *out = info;
  return values;
}
}  // namespace

std::vector<float> File::ReadFloat32(const std::string& dataset_path, DatasetInfo* info) const {
  Handle ds = OpenDataset(dataset_path);
  return ReadNumeric<float>(*this, ds.get(), dataset_path, H5T_NATIVE_FLOAT, info);
}

std::vector<double> File::ReadFloat64(const std::string& dataset_path, DatasetInfo* info) const {
  Handle ds = OpenDataset(dataset_path);
  return ReadNumeric<double>(*this, ds.get(), dataset_path, H5T_NATIVE_DOUBLE, info);
}

std::vector<std::int64_t> File::ReadInt64(const std::string& dataset_path, DatasetInfo* info) const {
  Handle ds = OpenDataset(dataset_path);
  return ReadNumeric<std::int64_t>(*this, ds.get(), dataset_path, H5T_NATIVE_INT64, info);
}

std::int64_t File::ReadIntScalar(const std::string& dataset_path) const {
  DatasetInfo info;
  const std::vector<std::int64_t> v = ReadInt64(dataset_path, &info);
  if (v.size() != 1) Fail(dataset_path, "a single integer", info.ShapeString());
  return v[0];
}

double File::ReadNumberScalar(const std::string& dataset_path) const {
  DatasetInfo info;
  const std::vector<double> v = ReadFloat64(dataset_path, &info);
  if (v.size() != 1) Fail(dataset_path, "a single number", info.ShapeString());
  return v[0];
}

std::vector<std::string> File::ReadStrings(const std::string& dataset_path) const {
  Handle ds = OpenDataset(dataset_path);
  Handle type(H5Dget_type(ds.get()));
  Handle space(H5Dget_space(ds.get()));
  const DatasetInfo info = InfoFrom(type.get(), space.get());
  if (info.dtype != DType::kString) Fail(dataset_path, "a string", DTypeName(info.dtype));
  CheckReadSize(dataset_path, info, type.get(), ds.get(), 0);
  const hid_t ds_id = ds.get();
  std::vector<std::string> values = ReadStringValues(type.get(), info.ElementCount(), [&](hid_t mem, void* buf) {
    return H5Dread(ds_id, mem, H5S_ALL, H5S_ALL, H5P_DEFAULT, buf);
  });
  if (static_cast<std::int64_t>(values.size()) != info.ElementCount()) {
    Fail(dataset_path, "readable strings", "a read error (damaged or truncated file)");
  }
  return values;
}

std::string File::ReadString(const std::string& dataset_path) const {
  const std::vector<std::string> values = ReadStrings(dataset_path);
  if (values.size() != 1) Fail(dataset_path, "one string", std::to_string(values.size()) + " strings");
  return values[0];
}

bool File::HasAttribute(const std::string& object_path, const std::string& name) const {
  if (!Exists(object_path)) return false;
  return H5Aexists_by_name(file_.get(), object_path.c_str(), name.c_str(), H5P_DEFAULT) > 0;
}

DatasetInfo File::AttributeInfo(const std::string& object_path, const std::string& name) const {
  const std::string item = object_path + "@" + name;
  if (!HasAttribute(object_path, name)) Fail(item, "an attribute", "nothing (missing)");
  Handle attr(H5Aopen_by_name(file_.get(), object_path.c_str(), name.c_str(), H5P_DEFAULT, H5P_DEFAULT));
  Handle type(H5Aget_type(attr.get()));
  Handle space(H5Aget_space(attr.get()));
  if (!attr.valid() || !type.valid() || !space.valid()) Fail(item, "a readable attribute", "an unreadable one");
  return InfoFrom(type.get(), space.get());
}

std::string File::ReadStringAttribute(const std::string& object_path, const std::string& name) const {
  const std::string item = object_path + "@" + name;
  const DatasetInfo info = AttributeInfo(object_path, name);
  if (info.dtype != DType::kString) Fail(item, "a string", DTypeName(info.dtype));
  if (info.ElementCount() != 1) Fail(item, "one string", info.ShapeString());
  Handle attr(H5Aopen_by_name(file_.get(), object_path.c_str(), name.c_str(), H5P_DEFAULT, H5P_DEFAULT));
  Handle type(H5Aget_type(attr.get()));
  CheckReadSize(item, info, type.get(), -1, 0);
  const hid_t attr_id = attr.get();
  const std::vector<std::string> values =
      ReadStringValues(type.get(), 1, [&](hid_t mem, void* buf) { return H5Aread(attr_id, mem, buf); });
  if (values.size() != 1) Fail(item, "a readable string", "a read error");
  return values[0];
}

double File::ReadNumberAttribute(const std::string& object_path, const std::string& name) const {
  const std::string item = object_path + "@" + name;
  const DatasetInfo info = AttributeInfo(object_path, name);
  if (info.dtype == DType::kString || info.dtype == DType::kOther) Fail(item, "a number", DTypeName(info.dtype));
  if (info.ElementCount() != 1) Fail(item, "one number", info.ShapeString());
  Handle attr(H5Aopen_by_name(file_.get(), object_path.c_str(), name.c_str(), H5P_DEFAULT, H5P_DEFAULT));
  double value = 0;
  if (H5Aread(attr.get(), H5T_NATIVE_DOUBLE, &value) < 0) Fail(item, "a readable number", "a read error");
  return value;
}

// ---------------------------------------------------------------------------------------------- writing

namespace {
// A creation property list that stores no modification times in the object's header: the same content
// gives the same bytes (reproducible builds, SOURCE_DATE_EPOCH).
Handle Untimed(hid_t list_class) {
  Handle list(H5Pcreate(list_class));
  H5Pset_obj_track_times(list.get(), false);
  return list;
}
}  // namespace

void File::EnsureParents(const std::string& object_path) {
  const std::vector<std::string> parts = SplitPath(object_path);
  std::string prefix;
  for (size_t i = 0; i + 1 < parts.size(); ++i) {
    prefix += "/" + parts[i];
    if (!Exists(prefix)) {
      Handle g(H5Gcreate2(file_.get(), prefix.c_str(), H5P_DEFAULT, Untimed(H5P_GROUP_CREATE).get(), H5P_DEFAULT));
      if (!g.valid()) Fail(prefix, "a new group", "HDF5 could not create it");
    }
  }
}

void File::CreateGroup(const std::string& group_path) {
  if (IsGroup(group_path)) return;
  EnsureParents(group_path);
  Handle g(H5Gcreate2(file_.get(), group_path.c_str(), H5P_DEFAULT, Untimed(H5P_GROUP_CREATE).get(), H5P_DEFAULT));
  if (!g.valid()) Fail(group_path, "a new group", "HDF5 could not create it");
}

void File::WriteNumeric(const std::string& dataset_path, hid_t mem_type, hid_t file_type, const void* data,
                        const std::vector<std::int64_t>& dims) {
  EnsureParents(dataset_path);
  std::vector<hsize_t> h_dims(dims.begin(), dims.end());
  Handle space(dims.empty() ? H5Screate(H5S_SCALAR)
                            : H5Screate_simple(static_cast<int>(h_dims.size()), h_dims.data(), nullptr));
  Handle ds(H5Dcreate2(file_.get(), dataset_path.c_str(), file_type, space.get(), H5P_DEFAULT,
                       Untimed(H5P_DATASET_CREATE).get(), H5P_DEFAULT));
  if (!ds.valid()) Fail(dataset_path, "a new dataset", "HDF5 could not create it");
  std::int64_t count = 1;
  for (std::int64_t d : dims) count *= d;
  if (count > 0 && H5Dwrite(ds.get(), mem_type, H5S_ALL, H5S_ALL, H5P_DEFAULT, data) < 0) {
    Fail(dataset_path, "written data", "a write error");
  }
}

void File::WriteFloat32(const std::string& p, const float* d, const std::vector<std::int64_t>& dims) {
  WriteNumeric(p, H5T_NATIVE_FLOAT, H5T_IEEE_F32LE, d, dims);
}
void File::WriteFloat64(const std::string& p, const double* d, const std::vector<std::int64_t>& dims) {
  WriteNumeric(p, H5T_NATIVE_DOUBLE, H5T_IEEE_F64LE, d, dims);
}
void File::WriteInt32(const std::string& p, const std::int32_t* d, const std::vector<std::int64_t>& dims) {
  WriteNumeric(p, H5T_NATIVE_INT32, H5T_STD_I32LE, d, dims);
}
void File::WriteInt64(const std::string& p, const std::int64_t* d, const std::vector<std::int64_t>& dims) {
  WriteNumeric(p, H5T_NATIVE_INT64, H5T_STD_I64LE, d, dims);
}
void File::WriteUInt32(const std::string& p, const std::uint32_t* d, const std::vector<std::int64_t>& dims) {
  WriteNumeric(p, H5T_NATIVE_UINT32, H5T_STD_U32LE, d, dims);
}
void File::WriteUInt8(const std::string& p, const std::uint8_t* d, const std::vector<std::int64_t>& dims) {
  WriteNumeric(p, H5T_NATIVE_UINT8, H5T_STD_U8LE, d, dims);
}
void File::WriteInt32Scalar(const std::string& p, std::int32_t value) { WriteInt32(p, &value, {}); }

namespace {
Handle FixedStringType(size_t length) {
  Handle type(H5Tcopy(H5T_C_S1));
  H5Tset_size(type.get(), std::max<size_t>(length, 1) + 1);  // room for the terminating NUL
  H5Tset_strpad(type.get(), H5T_STR_NULLTERM);
  H5Tset_cset(type.get(), H5T_CSET_ASCII);
  return type;
}
}  // namespace

void File::WriteString(const std::string& dataset_path, const std::string& value, bool one_element_array) {
  EnsureParents(dataset_path);
  Handle type = FixedStringType(value.size());
  const hsize_t one = 1;
  Handle space(one_element_array ? H5Screate_simple(1, &one, nullptr) : H5Screate(H5S_SCALAR));
  Handle ds(H5Dcreate2(file_.get(), dataset_path.c_str(), type.get(), space.get(), H5P_DEFAULT,
                       Untimed(H5P_DATASET_CREATE).get(), H5P_DEFAULT));
  if (!ds.valid()) Fail(dataset_path, "a new string dataset", "HDF5 could not create it");
  std::vector<char> buffer(H5Tget_size(type.get()), '\0');
  std::memcpy(buffer.data(), value.data(), value.size());
  if (H5Dwrite(ds.get(), type.get(), H5S_ALL, H5S_ALL, H5P_DEFAULT, buffer.data()) < 0) {
    Fail(dataset_path, "written string", "a write error");
  }
}

void File::WriteStrings(const std::string& dataset_path, const std::vector<std::string>& values) {
  EnsureParents(dataset_path);
  size_t longest = 0;
  for (const std::string& v : values) longest = std::max(longest, v.size());
  Handle type = FixedStringType(longest);
  const size_t size = H5Tget_size(type.get());
  const hsize_t count = values.size();
  Handle space(H5Screate_simple(1, &count, nullptr));
  Handle ds(H5Dcreate2(file_.get(), dataset_path.c_str(), type.get(), space.get(), H5P_DEFAULT,
                       Untimed(H5P_DATASET_CREATE).get(), H5P_DEFAULT));
  if (!ds.valid()) Fail(dataset_path, "a new string dataset", "HDF5 could not create it");
  std::vector<char> buffer(size * values.size(), '\0');
  for (size_t i = 0; i < values.size(); ++i) std::memcpy(buffer.data() + i * size, values[i].data(), values[i].size());
  if (!values.empty() && H5Dwrite(ds.get(), type.get(), H5S_ALL, H5S_ALL, H5P_DEFAULT, buffer.data()) < 0) {
    Fail(dataset_path, "written strings", "a write error");
  }
}

void File::WriteStringAttribute(const std::string& object_path, const std::string& name, const std::string& value,
                                bool one_element_array) {
  Handle type = FixedStringType(value.size());
  const hsize_t one = 1;
  Handle space(one_element_array ? H5Screate_simple(1, &one, nullptr) : H5Screate(H5S_SCALAR));
  Handle attr(H5Acreate_by_name(file_.get(), object_path.c_str(), name.c_str(), type.get(), space.get(), H5P_DEFAULT,
                                H5P_DEFAULT, H5P_DEFAULT));
  if (!attr.valid()) Fail(object_path + "@" + name, "a new attribute", "HDF5 could not create it");
  std::vector<char> buffer(H5Tget_size(type.get()), '\0');
  std::memcpy(buffer.data(), value.data(), value.size());
  if (H5Awrite(attr.get(), type.get(), buffer.data()) < 0) Fail(object_path + "@" + name, "written", "a write error");
}

void File::WriteNumberAttribute(const std::string& object_path, const std::string& name, double value) {
  Handle space(H5Screate(H5S_SCALAR));
  Handle attr(H5Acreate_by_name(file_.get(), object_path.c_str(), name.c_str(), H5T_IEEE_F64LE, space.get(),
                                H5P_DEFAULT, H5P_DEFAULT, H5P_DEFAULT));
  if (!attr.valid()) Fail(object_path + "@" + name, "a new attribute", "HDF5 could not create it");
  if (H5Awrite(attr.get(), H5T_NATIVE_DOUBLE, &value) < 0) Fail(object_path + "@" + name, "written", "a write error");
}

void File::Delete(const std::string& object_path) {
  if (!Exists(object_path)) Fail(object_path, "an object to delete", "nothing (missing)");
  if (H5Ldelete(file_.get(), object_path.c_str(), H5P_DEFAULT) < 0) Fail(object_path, "deleted", "an HDF5 error");
}

void File::DeleteAttribute(const std::string& object_path, const std::string& name) {
  if (!HasAttribute(object_path, name)) Fail(object_path + "@" + name, "an attribute to delete", "nothing (missing)");
  if (H5Adelete_by_name(file_.get(), object_path.c_str(), name.c_str(), H5P_DEFAULT) < 0) {
    Fail(object_path + "@" + name, "deleted", "an HDF5 error");
  }
}

void File::Close() {
  if (!file_.valid()) return;
  const hid_t id = file_.get();
  if (H5Fflush(id, H5F_SCOPE_GLOBAL) < 0) Fail("file", "flushed to disk", "a write error (disk full?)");
  Handle closed(std::move(file_));
  (void)closed;
}

}  // namespace mm::h5
