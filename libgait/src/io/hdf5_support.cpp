#include "hdf5_support.hpp"

#include <algorithm>
#include <cerrno>
#include <cstdio>
#include <cstdint>
#include <cstdlib>
#include <cstring>
#include <limits>

#include "gait/errors.hpp"

namespace gait::io::h5 {

namespace fs = std::filesystem;

ErrorSilencer::ErrorSilencer() {
  H5Eget_auto2(H5E_DEFAULT, &saved_function_, &saved_data_);
  H5Eset_auto2(H5E_DEFAULT, nullptr, nullptr);
}

ErrorSilencer::~ErrorSilencer() { H5Eset_auto2(H5E_DEFAULT, saved_function_, saved_data_); }

namespace {

herr_t collect_description(unsigned, const H5E_error2_t* error, void* client) {
  auto* descriptions = static_cast<std::vector<std::string>*>(client);
  if (error->desc && *error->desc) descriptions->emplace_back(error->desc);
  return 0;
}

bool contains_ignoring_case(std::string text, std::string word) {
  std::transform(text.begin(), text.end(), text.begin(), ::tolower);
  std::transform(word.begin(), word.end(), word.begin(), ::tolower);
  return text.find(word) != std::string::npos;
}

/// A fixed-length, NUL-terminated UTF-8 string type able to hold `length` bytes.
Id fixed_string_type(std::size_t length) {
  Id type(H5Tcopy(H5T_C_S1), H5Tclose);
  H5Tset_size(type.get(), length + 1);
  H5Tset_strpad(type.get(), H5T_STR_NULLTERM);
  H5Tset_cset(type.get(), H5T_CSET_UTF8);
  return type;
}

/// Object-creation settings shared by groups and datasets: no time stamps, so that writing the
/// same table twice gives the same bytes; attributes kept compact in the checksummed header.
void set_common_object_properties(hid_t plist) {
  H5Pset_obj_track_times(plist, false);
  H5Pset_attr_phase_change(plist, 64, 48);
}

/// Classifies a failure from the HDF5 error stack for a user-facing message.
std::string describe_failure(const std::string& summary) {
  if (contains_ignoring_case(summary, "truncated")) return "truncated (" + summary + ")";
  if (contains_ignoring_case(summary, "checksum")) return "corrupt: checksum mismatch (" + summary + ")";
  return "corrupt or unreadable (" + (summary.empty() ? std::string("no HDF5 detail") : summary) + ")";
}

std::vector<std::string> split_fixed_strings(const std::vector<char>& buffer, std::size_t width,
                                             std::size_t count, H5T_str_t padding) {
  std::vector<std::string> values;
  values.reserve(count);
  for (std::size_t i = 0; i < count; ++i) {
    const char* begin = buffer.data() + i * width;
    std::size_t length = 0;
    while (length < width && begin[length] != '\0') ++length;
    std::string value(begin, length);
    if (padding == H5T_STR_SPACEPAD)
      while (!value.empty() && value.back() == ' ') value.pop_back();
    values.push_back(std::move(value));
  }
  return values;
}

}  // namespace

std::string error_stack_summary() {
  std::vector<std::string> descriptions;
  const hid_t stack = H5Eget_current_stack();
  if (stack >= 0) {
    H5Ewalk2(stack, H5E_WALK_DOWNWARD, collect_description, &descriptions);
    H5Eclose_stack(stack);
  }
  std::reverse(descriptions.begin(), descriptions.end());
  if (descriptions.size() > 3) descriptions.resize(3);
  std::string summary;
  for (const auto& description : descriptions) summary += (summary.empty() ? "" : "; ") + description;
  return summary;
}

std::string common_unit(const std::vector<std::string>& units) {
  if (units.empty()) return "";
  for (const auto& unit : units)
    if (unit != units.front()) return "mixed";
  return units.front();
}

// ---------------------------------------------------------------------------------------------
// Writer

void Writer::fail(const std::string& path, const std::string& what) const {
  throw OutputError(ExitCode::io_error, "writing " + label_ + ": " + path + ": " + what);
}

namespace {

// File-image callbacks of the core driver (C callbacks: no exception may escape).
void* image_malloc(std::size_t size, H5FD_file_image_op_t, void* user) {
  auto* image = static_cast<MemoryFile::Image*>(user);
  image->buffer = std::malloc(size);
  image->size = image->buffer ? size : 0;
  return image->buffer;
}

void* image_memcpy(void* destination, const void* source, std::size_t size, H5FD_file_image_op_t, void*) {
  return std::memcpy(destination, source, size);
}

void* image_realloc(void* pointer, std::size_t size, H5FD_file_image_op_t, void* user) {
  auto* image = static_cast<MemoryFile::Image*>(user);
  void* grown = std::realloc(pointer, size);
  if (grown) {
    image->buffer = grown;
    image->size = size;
  }
  return grown;
}

herr_t image_free(void* pointer, H5FD_file_image_op_t operation, void* user) {
  auto* image = static_cast<MemoryFile::Image*>(user);
  herr_t status = 0;
  if (operation == H5FD_FILE_IMAGE_OP_FILE_CLOSE && pointer != nullptr && pointer == image->buffer) {
    try {
      image->closed_bytes.assign(static_cast<const char*>(pointer), image->size);
      image->captured = true;
    } catch (...) {
      status = -1;
    }
  }
  if (pointer == image->buffer) {
    image->buffer = nullptr;
    image->size = 0;
  }
  std::free(pointer);
  return status;
}

void* image_udata_copy(void* user) { return user; }
herr_t image_udata_free(void*) { return 0; }

/// End-of-file address from a version 2 or 3 superblock (offset 28, 8-byte little-endian), or 0.
std::size_t superblock_end_of_file(const std::string& bytes) {
  static const char signature[8] = {'\x89', 'H', 'D', 'F', '\r', '\n', '\x1a', '\n'};
  if (bytes.size() < 48 || std::memcmp(bytes.data(), signature, 8) != 0) return 0;
  if ((bytes[8] != 2 && bytes[8] != 3) || bytes[9] != 8) return 0;
  std::uint64_t end = 0;
  for (int i = 7; i >= 0; --i) end = (end << 8) | static_cast<unsigned char>(bytes[28 + i]);
  return end <= bytes.size() ? static_cast<std::size_t>(end) : 0;
}

}  // namespace

MemoryFile::MemoryFile(const Writer& writer, const std::string& name) : writer_(writer) {
  Id fcpl(H5Pcreate(H5P_FILE_CREATE), H5Pclose);
  Id fapl(H5Pcreate(H5P_FILE_ACCESS), H5Pclose);
  if (!fcpl.valid() || !fapl.valid()) writer.fail("/", "HDF5 property lists: " + error_stack_summary());
  // The file-creation list also creates the root group: without this its header carries time stamps.
  set_common_object_properties(fcpl.get());
  H5Pset_libver_bounds(fapl.get(), H5F_LIBVER_V110, H5F_LIBVER_V110);
  H5Pset_fclose_degree(fapl.get(), H5F_CLOSE_STRONG);
  H5Pset_fapl_core(fapl.get(), 64 * 1024, false);
  H5FD_file_image_callbacks_t callbacks = {image_malloc,     image_memcpy,     image_realloc, image_free,
                                           image_udata_copy, image_udata_free, &image_};
  if (H5Pset_file_image_callbacks(fapl.get(), &callbacks) < 0)
    writer.fail("/", "HDF5 file-image callbacks: " + error_stack_summary());
  file_ = Id(H5Fcreate(name.c_str(), H5F_ACC_TRUNC, fcpl.get(), fapl.get()), H5Fclose);
  if (!file_.valid()) writer.fail("/", "cannot create HDF5 file in memory: " + error_stack_summary());
}

MemoryFile::~MemoryFile() { file_.reset(); }

std::string MemoryFile::finish() {
  if (H5Fclose(file_.release()) < 0) writer_.fail("/", "close: " + error_stack_summary());
  if (!image_.captured) writer_.fail("/", "HDF5 did not hand over the file image at close");
  std::string bytes = std::move(image_.closed_bytes);
  const std::size_t end = superblock_end_of_file(bytes);
  if (end > 0) bytes.resize(end);  // the driver's buffer grows in 64 kB steps
  return bytes;
}

Id Writer::create_group(const Place& parent, const std::string& name) const {
  const std::string path = parent.child(name);
  if (name.empty() || name == "." || name == ".." || name.find('/') != std::string::npos)
    throw DataError("writing " + label_ + ": " + path + ": '" + name +
                    "' cannot be an HDF5 group name (empty, '.', '..' or contains '/')");
  Id gcpl(H5Pcreate(H5P_GROUP_CREATE), H5Pclose);
  set_common_object_properties(gcpl.get());
  Id group(H5Gcreate2(parent.id, name.c_str(), H5P_DEFAULT, gcpl.get(), H5P_DEFAULT), H5Gclose);
  if (!group.valid()) fail(path, "cannot create group: " + error_stack_summary());
  return group;
}

void Writer::attr_strings(const Place& at, const std::string& name,
                          const std::vector<std::string>& values) const {
  std::size_t width = 0;
  for (const auto& value : values) width = std::max(width, value.size());
  Id type = fixed_string_type(width);
  std::vector<char> buffer(values.size() * (width + 1), '\0');
  for (std::size_t i = 0; i < values.size(); ++i)
    std::memcpy(buffer.data() + i * (width + 1), values[i].data(), values[i].size());
  const hsize_t dims[1] = {values.size()};
  Id space(H5Screate_simple(1, dims, nullptr), H5Sclose);
  Id attr(H5Acreate2(at.id, name.c_str(), type.get(), space.get(), H5P_DEFAULT, H5P_DEFAULT), H5Aclose);
  if (!attr.valid() || (!values.empty() && H5Awrite(attr.get(), type.get(), buffer.data()) < 0))
    fail(at.path, "attribute '" + name + "': " + error_stack_summary());
}

void Writer::attr_string(const Place& at, const std::string& name, const std::string& value) const {
  Id type = fixed_string_type(value.size());
  std::vector<char> buffer(value.size() + 1, '\0');
  std::memcpy(buffer.data(), value.data(), value.size());
  Id space(H5Screate(H5S_SCALAR), H5Sclose);
  Id attr(H5Acreate2(at.id, name.c_str(), type.get(), space.get(), H5P_DEFAULT, H5P_DEFAULT), H5Aclose);
  if (!attr.valid() || H5Awrite(attr.get(), type.get(), buffer.data()) < 0)
    fail(at.path, "attribute '" + name + "': " + error_stack_summary());
}

void Writer::attr_double(const Place& at, const std::string& name, double value) const {
  Id space(H5Screate(H5S_SCALAR), H5Sclose);
  Id attr(H5Acreate2(at.id, name.c_str(), H5T_IEEE_F64LE, space.get(), H5P_DEFAULT, H5P_DEFAULT), H5Aclose);
  if (!attr.valid() || H5Awrite(attr.get(), H5T_NATIVE_DOUBLE, &value) < 0)
    fail(at.path, "attribute '" + name + "': " + error_stack_summary());
}

void Writer::attr_int(const Place& at, const std::string& name, long long value) const {
  Id space(H5Screate(H5S_SCALAR), H5Sclose);
  Id attr(H5Acreate2(at.id, name.c_str(), H5T_STD_I64LE, space.get(), H5P_DEFAULT, H5P_DEFAULT), H5Aclose);
  if (!attr.valid() || H5Awrite(attr.get(), H5T_NATIVE_LLONG, &value) < 0)
    fail(at.path, "attribute '" + name + "': " + error_stack_summary());
}

void Writer::attr_ints(const Place& at, const std::string& name, const std::vector<long long>& values) const {
  const hsize_t dims[1] = {values.size()};
  Id space(H5Screate_simple(1, dims, nullptr), H5Sclose);
  Id attr(H5Acreate2(at.id, name.c_str(), H5T_STD_I64LE, space.get(), H5P_DEFAULT, H5P_DEFAULT), H5Aclose);
  if (!attr.valid() || (!values.empty() && H5Awrite(attr.get(), H5T_NATIVE_LLONG, values.data()) < 0))
    fail(at.path, "attribute '" + name + "': " + error_stack_summary());
}

Id Writer::doubles(const Place& parent, const std::string& name, const std::vector<hsize_t>& dims,
                   const double* row_major) const {
  const std::string path = parent.child(name);
  hsize_t elements = 1;
  for (hsize_t d : dims) elements *= d;
  Id space(H5Screate_simple(static_cast<int>(dims.size()), dims.data(), nullptr), H5Sclose);
  Id dcpl(H5Pcreate(H5P_DATASET_CREATE), H5Pclose);
  set_common_object_properties(dcpl.get());
  if (elements > 0) {
    // One chunk holding the whole dataset, so that Fletcher32 can guard the raw data.
    H5Pset_chunk(dcpl.get(), static_cast<int>(dims.size()), dims.data());
    H5Pset_fletcher32(dcpl.get());
  }
  Id dataset(H5Dcreate2(parent.id, name.c_str(), H5T_IEEE_F64LE, space.get(), H5P_DEFAULT, dcpl.get(),
                        H5P_DEFAULT),
             H5Dclose);
  if (!dataset.valid()) fail(path, "cannot create dataset: " + error_stack_summary());
  if (elements > 0 && H5Dwrite(dataset.get(), H5T_NATIVE_DOUBLE, H5S_ALL, H5S_ALL, H5P_DEFAULT, row_major) < 0)
    fail(path, "cannot write dataset: " + error_stack_summary());
  return dataset;
}

Id Writer::vector(const Place& parent, const std::string& name, const Eigen::VectorXd& v) const {
  return doubles(parent, name, {static_cast<hsize_t>(v.size())}, v.data());
}

Id Writer::matrix(const Place& parent, const std::string& name, const Eigen::MatrixXd& m) const {
  const Eigen::Matrix<double, Eigen::Dynamic, Eigen::Dynamic, Eigen::RowMajor> row_major = m;
  return doubles(parent, name, {static_cast<hsize_t>(m.rows()), static_cast<hsize_t>(m.cols())},
                 row_major.data());
}

Id Writer::complex_vector(const Place& parent, const std::string& name, const Eigen::VectorXcd& v) const {
  std::vector<double> buffer(2 * static_cast<std::size_t>(v.size()));
  for (Eigen::Index i = 0; i < v.size(); ++i) {
    buffer[2 * i] = v[i].real();
    buffer[2 * i + 1] = v[i].imag();
  }
  return doubles(parent, name, {static_cast<hsize_t>(v.size()), 2}, buffer.data());
}

Id Writer::text(const Place& parent, const std::string& name, const std::string& value) const {
  const std::string path = parent.child(name);
  Id type = fixed_string_type(value.size());
  std::vector<char> buffer(value.size() + 1, '\0');
  std::memcpy(buffer.data(), value.data(), value.size());
  const hsize_t dims[1] = {1};
  Id space(H5Screate_simple(1, dims, nullptr), H5Sclose);
  Id dcpl(H5Pcreate(H5P_DATASET_CREATE), H5Pclose);
  set_common_object_properties(dcpl.get());
  H5Pset_chunk(dcpl.get(), 1, dims);
  H5Pset_fletcher32(dcpl.get());
  Id dataset(H5Dcreate2(parent.id, name.c_str(), type.get(), space.get(), H5P_DEFAULT, dcpl.get(), H5P_DEFAULT),
             H5Dclose);
  if (!dataset.valid() || H5Dwrite(dataset.get(), type.get(), H5S_ALL, H5S_ALL, H5P_DEFAULT, buffer.data()) < 0)
    fail(path, "cannot write text: " + error_stack_summary());
  return dataset;
}

// ---------------------------------------------------------------------------------------------
// Reader

void Reader::fail(const std::string& path, const std::string& what) const {
  throw DataError(label_ + ": " + path + ": " + what);
}

Id Reader::open_file(const fs::path& path) const {
  std::error_code error;
  const auto status = fs::status(path, error);
  if (!fs::exists(status)) throw NoInputError(label_ + ": no such file");
  if (fs::is_directory(status)) throw NoInputError(label_ + ": is a directory, expected an HDF5 file");
  if (std::FILE* probe = std::fopen(path.c_str(), "rb")) {
    std::fclose(probe);
  } else {
    throw NoInputError(label_ + ": cannot open: " + std::strerror(errno));
  }
  const htri_t is_hdf5 = H5Fis_hdf5(path.c_str());
  if (is_hdf5 == 0) throw DataError(label_ + ": not an HDF5 file");
  if (is_hdf5 < 0) throw DataError(label_ + ": not a readable HDF5 file: " + describe_failure(error_stack_summary()));
  Id fapl(H5Pcreate(H5P_FILE_ACCESS), H5Pclose);
  H5Pset_fclose_degree(fapl.get(), H5F_CLOSE_STRONG);
  const hid_t file = H5Fopen(path.c_str(), H5F_ACC_RDONLY, fapl.get());
  if (file < 0) throw DataError(label_ + ": " + describe_failure(error_stack_summary()));
  return Id(file, H5Fclose);
}

bool Reader::has_link(const Place& parent, const std::string& name) const {
  const htri_t exists = H5Lexists(parent.id, name.c_str(), H5P_DEFAULT);
  if (exists < 0) fail(parent.child(name), describe_failure(error_stack_summary()));
  return exists > 0;
}

bool Reader::has_attr(const Place& at, const std::string& name) const {
  const htri_t exists = H5Aexists(at.id, name.c_str());
  if (exists < 0) fail(at.path, "attribute '" + name + "': " + describe_failure(error_stack_summary()));
  return exists > 0;
}

Id Reader::open_group(const Place& parent, const std::string& name) const {
  const std::string path = parent.child(name);
  if (!has_link(parent, name)) fail(path, "missing group");
  H5O_info_t info;
  if (H5Oget_info_by_name2(parent.id, name.c_str(), &info, H5O_INFO_BASIC, H5P_DEFAULT) < 0)
    fail(path, describe_failure(error_stack_summary()));
  if (info.type != H5O_TYPE_GROUP) fail(path, "expected a group");
  Id group(H5Gopen2(parent.id, name.c_str(), H5P_DEFAULT), H5Gclose);
  if (!group.valid()) fail(path, describe_failure(error_stack_summary()));
  return group;
}

Id Reader::open_dataset(const Place& parent, const std::string& name) const {
  const std::string path = parent.child(name);
  if (!has_link(parent, name)) fail(path, "missing dataset");
  H5O_info_t info;
  if (H5Oget_info_by_name2(parent.id, name.c_str(), &info, H5O_INFO_BASIC, H5P_DEFAULT) < 0)
    fail(path, describe_failure(error_stack_summary()));
  if (info.type != H5O_TYPE_DATASET) fail(path, "expected a dataset");
  Id dataset(H5Dopen2(parent.id, name.c_str(), H5P_DEFAULT), H5Dclose);
  if (!dataset.valid()) fail(path, describe_failure(error_stack_summary()));
  return dataset;
}

namespace {

/// Reads `count` strings of any HDF5 string type (fixed or variable length) from an attribute
/// or dataset through `read(memory_type, buffer)`.
template <typename ReadFunction>
std::optional<std::vector<std::string>> read_strings(hid_t file_type, std::size_t count, ReadFunction read,
                                                    std::string& error) {
  if (H5Tget_class(file_type) != H5T_STRING) {
    error = "expected a string";
    return std::nullopt;
  }
  if (count == 0) return std::vector<std::string>{};
  const htri_t variable = H5Tis_variable_str(file_type);
  if (variable < 0) {
    error = error_stack_summary();
    return std::nullopt;
  }
  if (variable > 0) {
    Id memory_type(H5Tcopy(H5T_C_S1), H5Tclose);
    H5Tset_size(memory_type.get(), H5T_VARIABLE);
    H5Tset_cset(memory_type.get(), H5Tget_cset(file_type));
    std::vector<char*> pointers(count, nullptr);
    if (read(memory_type.get(), pointers.data()) < 0) {
      error = describe_failure(error_stack_summary());
      return std::nullopt;
    }
    std::vector<std::string> values;
    for (char* p : pointers) {
      values.emplace_back(p ? p : "");
      H5free_memory(p);
    }
    return values;
  }
  const std::size_t width = H5Tget_size(file_type);
  const H5T_str_t padding = H5Tget_strpad(file_type);
  Id memory_type(H5Tcopy(H5T_C_S1), H5Tclose);
  H5Tset_size(memory_type.get(), width);
  H5Tset_strpad(memory_type.get(), padding == H5T_STR_SPACEPAD ? H5T_STR_NULLPAD : padding);
  H5Tset_cset(memory_type.get(), H5Tget_cset(file_type));
  std::vector<char> buffer(std::max<std::size_t>(1, width * count), '\0');
  if (read(memory_type.get(), buffer.data()) < 0) {
    error = describe_failure(error_stack_summary());
    return std::nullopt;
  }
  return split_fixed_strings(buffer, width, count, padding);
}

/// Number of elements of a dataspace; fails on implausible sizes (corrupt dimensions).
bool element_count(hid_t space, std::vector<hsize_t>& dims, hsize_t& elements) {
  const int rank = H5Sget_simple_extent_ndims(space);
  if (rank < 0) return false;
  dims.assign(static_cast<std::size_t>(rank), 0);
  if (rank > 0 && H5Sget_simple_extent_dims(space, dims.data(), nullptr) < 0) return false;
  elements = 1;
  for (hsize_t d : dims) {
    if (d != 0 && elements > (hsize_t{1} << 31) / d) return false;
    elements *= d;
  }
  return true;
}

}  // namespace

std::vector<std::string> Reader::attr_strings(const Place& at, const std::string& name) const {
  if (!has_attr(at, name)) fail(at.path, "missing attribute '" + name + "'");
  Id attr(H5Aopen(at.id, name.c_str(), H5P_DEFAULT), H5Aclose);
  Id type(H5Aget_type(attr.get()), H5Tclose);
  Id space(H5Aget_space(attr.get()), H5Sclose);
  std::vector<hsize_t> dims;
  hsize_t elements = 0;
  if (!attr.valid() || !type.valid() || !space.valid() || !element_count(space.get(), dims, elements))
    fail(at.path, "attribute '" + name + "': " + describe_failure(error_stack_summary()));
  if (dims.size() > 1) fail(at.path, "attribute '" + name + "': expected a list of strings");
  std::string error;
  auto values = read_strings(type.get(), elements,
                             [&](hid_t memory_type, void* buffer) { return H5Aread(attr.get(), memory_type, buffer); },
                             error);
  if (!values) fail(at.path, "attribute '" + name + "': " + error);
  return *values;
}

std::string Reader::attr_string(const Place& at, const std::string& name) const {
  auto values = attr_strings(at, name);
  if (values.size() != 1) fail(at.path, "attribute '" + name + "': expected one string");
  return values.front();
}

namespace {

template <typename T>
bool read_numeric_attribute(hid_t attr, hid_t memory_type, std::vector<T>& values, std::string& error) {
  Id type(H5Aget_type(attr), H5Tclose);
  Id space(H5Aget_space(attr), H5Sclose);
  std::vector<hsize_t> dims;
  hsize_t elements = 0;
  if (!type.valid() || !space.valid() || !element_count(space.get(), dims, elements)) {
    error = describe_failure(error_stack_summary());
    return false;
  }
  const H5T_class_t type_class = H5Tget_class(type.get());
  if (type_class != H5T_INTEGER && type_class != H5T_FLOAT) {
    error = "expected a number";
    return false;
  }
  values.resize(elements);
  if (elements > 0 && H5Aread(attr, memory_type, values.data()) < 0) {
    error = describe_failure(error_stack_summary());
    return false;
  }
  return true;
}

}  // namespace

double Reader::attr_double(const Place& at, const std::string& name) const {
  if (!has_attr(at, name)) fail(at.path, "missing attribute '" + name + "'");
  Id attr(H5Aopen(at.id, name.c_str(), H5P_DEFAULT), H5Aclose);
  std::vector<double> values;
  std::string error;
  if (!attr.valid()) fail(at.path, "attribute '" + name + "': " + describe_failure(error_stack_summary()));
  if (!read_numeric_attribute(attr.get(), H5T_NATIVE_DOUBLE, values, error))
    fail(at.path, "attribute '" + name + "': " + error);
  if (values.size() != 1) fail(at.path, "attribute '" + name + "': expected one number");
  return values.front();
}

std::vector<long long> Reader::attr_ints(const Place& at, const std::string& name) const {
  if (!has_attr(at, name)) fail(at.path, "missing attribute '" + name + "'");
  Id attr(H5Aopen(at.id, name.c_str(), H5P_DEFAULT), H5Aclose);
  std::vector<long long> values;
  std::string error;
  if (!attr.valid()) fail(at.path, "attribute '" + name + "': " + describe_failure(error_stack_summary()));
  if (!read_numeric_attribute(attr.get(), H5T_NATIVE_LLONG, values, error))
    fail(at.path, "attribute '" + name + "': " + error);
  return values;
}

long long Reader::attr_int(const Place& at, const std::string& name) const {
  auto values = attr_ints(at, name);
  if (values.size() != 1) fail(at.path, "attribute '" + name + "': expected one integer");
  return values.front();
}

Reader::Array Reader::doubles(const Place& dataset) const {
  Id type(H5Dget_type(dataset.id), H5Tclose);
  Id space(H5Dget_space(dataset.id), H5Sclose);
  Array array;
  hsize_t elements = 0;
  if (!type.valid() || !space.valid() || !element_count(space.get(), array.dims, elements))
    fail(dataset.path, describe_failure(error_stack_summary()));
  const H5T_class_t type_class = H5Tget_class(type.get());
  if (type_class != H5T_INTEGER && type_class != H5T_FLOAT) fail(dataset.path, "expected a numeric dataset");
  array.data.resize(elements);
  if (elements > 0 &&
      H5Dread(dataset.id, H5T_NATIVE_DOUBLE, H5S_ALL, H5S_ALL, H5P_DEFAULT, array.data.data()) < 0)
    fail(dataset.path, describe_failure(error_stack_summary()));
  return array;
}

Eigen::VectorXd Reader::vector(const Place& dataset) const {
  Array array = doubles(dataset);
  if (array.dims.size() != 1)
    fail(dataset.path, "expected a 1-D dataset, found rank " + std::to_string(array.dims.size()));
  return Eigen::Map<const Eigen::VectorXd>(array.data.data(), static_cast<Eigen::Index>(array.data.size()));
}

Eigen::MatrixXd Reader::matrix(const Place& dataset) const {
  Array array = doubles(dataset);
  if (array.dims.size() != 2)
    fail(dataset.path, "expected a 2-D dataset, found rank " + std::to_string(array.dims.size()));
  using RowMajor = Eigen::Matrix<double, Eigen::Dynamic, Eigen::Dynamic, Eigen::RowMajor>;
  return Eigen::Map<const RowMajor>(array.data.data(), static_cast<Eigen::Index>(array.dims[0]),
                                    static_cast<Eigen::Index>(array.dims[1]));
}

Eigen::VectorXcd Reader::complex_vector(const Place& dataset) const {
  const Eigen::MatrixXd parts = matrix(dataset);
  if (parts.cols() != 2) fail(dataset.path, "expected [n, 2] (re, im), found " + std::to_string(parts.cols()) + " columns");
  Eigen::VectorXcd values(parts.rows());
  for (Eigen::Index i = 0; i < parts.rows(); ++i) values[i] = {parts(i, 0), parts(i, 1)};
  return values;
}

std::string Reader::text(const Place& dataset) const {
  Id type(H5Dget_type(dataset.id), H5Tclose);
  Id space(H5Dget_space(dataset.id), H5Sclose);
  std::vector<hsize_t> dims;
  hsize_t elements = 0;
  if (!type.valid() || !space.valid() || !element_count(space.get(), dims, elements))
    fail(dataset.path, describe_failure(error_stack_summary()));
  if (elements != 1) fail(dataset.path, "expected one string");
  std::string error;
  auto values = read_strings(
      type.get(), 1,
      [&](hid_t memory_type, void* buffer) {
        return H5Dread(dataset.id, memory_type, H5S_ALL, H5S_ALL, H5P_DEFAULT, buffer);
      },
      error);
  if (!values) fail(dataset.path, error);
  return values->front();
}

}  // namespace gait::io::h5
