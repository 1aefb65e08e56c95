#pragma once
// Thin RAII layer over the HDF5 C API used by the gait-table and gait-library files.
//
// Everything HDF5 reports goes through gait errors: the library's own error printing is switched
// off for the duration of a read or write (ErrorSilencer) and its error stack is turned into the
// reason of a DataError (reading) or OutputError (writing), prefixed with the file and the path
// inside the file.
//
// Integrity: files use the HDF5 1.10 format (superblock v3, version-2 object headers, all
// metadata checksummed) and every non-empty dataset is one chunk with the Fletcher32 filter, so
// a flipped byte anywhere in a file is reported instead of read as data. Strings are fixed-length
// (they live inside checksummed object headers or chunks, not in the unchecksummed global heap).
#include <hdf5.h>

#include <Eigen/Dense>

#include <filesystem>
#include <optional>
#include <string>
#include <vector>

namespace gait::io::h5 {

/// Switches HDF5's automatic error printing off while alive and restores the previous handler.
class ErrorSilencer {
 public:
  ErrorSilencer();
  ~ErrorSilencer();
  ErrorSilencer(const ErrorSilencer&) = delete;
  ErrorSilencer& operator=(const ErrorSilencer&) = delete;

 private:
  H5E_auto2_t saved_function_ = nullptr;
  void* saved_data_ = nullptr;
};

/// Descriptions on HDF5's current error stack, innermost (the actual cause) first, joined by
/// "; "; clears the stack. Empty if the stack is empty.
std::string error_stack_summary();

/// Owns one HDF5 identifier.
class Id {
 public:
  using Closer = herr_t (*)(hid_t);
  Id() = default;
  Id(hid_t id, Closer closer) : id_(id), closer_(closer) {}
  ~Id() { reset(); }
  Id(Id&& other) noexcept : id_(other.id_), closer_(other.closer_) { other.id_ = -1; }
  Id& operator=(Id&& other) noexcept {
    if (this != &other) {
      reset();
      id_ = other.id_;
      closer_ = other.closer_;
      other.id_ = -1;
    }
    return *this;
  }
  Id(const Id&) = delete;
  Id& operator=(const Id&) = delete;

  hid_t get() const { return id_; }
  bool valid() const { return id_ >= 0; }
  void reset() {
    if (id_ >= 0 && closer_) closer_(id_);
    id_ = -1;
  }
  /// Gives up ownership, e.g. to close a file explicitly and check the result.
  hid_t release() {
    const hid_t id = id_;
    id_ = -1;
    return id;
  }

 private:
  hid_t id_ = -1;
  Closer closer_ = nullptr;
};

/// An open group or dataset with its path inside the file, for messages.
struct Place {
  hid_t id;
  std::string path;
  std::string child(const std::string& name) const { return path == "/" ? "/" + name : path + "/" + name; }
};

/// Creates objects in a file being written. Failures throw gait::OutputError(io_error) naming
/// the file and path; invalid names throw gait::DataError.
class Writer {
 public:
  explicit Writer(std::string file_label) : label_(std::move(file_label)) {}


  Id create_group(const Place& parent, const std::string& name) const;

  void attr_string(const Place& at, const std::string& name, const std::string& value) const;
  void attr_strings(const Place& at, const std::string& name, const std::vector<std::string>& values) const;
  void attr_double(const Place& at, const std::string& name, double value) const;
  void attr_int(const Place& at, const std::string& name, long long value) const;
  void attr_ints(const Place& at, const std::string& name, const std::vector<long long>& values) const;

  /// A float64 dataset of the given shape from row-major data; returns it for attributes.
  Id doubles(const Place& parent, const std::string& name, const std::vector<hsize_t>& dims,
             const double* row_major) const;
  Id vector(const Place& parent, const std::string& name, const Eigen::VectorXd& v) const;
  /// Stored [rows, cols] row-major: element (i, j) at HDF5 index [i][j].
  Id matrix(const Place& parent, const std::string& name, const Eigen::MatrixXd& m) const;
  /// Stored [n, 2] with columns (re, im).
  Id complex_vector(const Place& parent, const std::string& name, const Eigen::VectorXcd& v) const;
  /// A one-element fixed-length string dataset (for long texts such as a robot file).
  Id text(const Place& parent, const std::string& name, const std::string& value) const;

  [[noreturn]] void fail(const std::string& path, const std::string& what) const;

 private:
  std::string label_;
};

/// An HDF5 file built in memory (core driver without backing store) with the integrity settings
/// described above. HDF5 itself never writes to disk: HDF5 1.10 cannot recover from a failed
/// disk write (a file whose close failed stays registered and crashes the library at exit), so
/// the caller writes the finished bytes itself. The bytes are captured through the file-image
/// callbacks when the core driver releases its buffer at close; H5Fget_file_image is not used
/// because in HDF5 1.10.8 it clears the superblock status flags without updating the
/// superblock checksum.
class MemoryFile {
 public:
  /// `name` only identifies the file inside HDF5.
  MemoryFile(const Writer& writer, const std::string& name);
  ~MemoryFile();
  MemoryFile(const MemoryFile&) = delete;
  MemoryFile& operator=(const MemoryFile&) = delete;

  hid_t id() const { return file_.get(); }
  /// Closes the file and returns its bytes (up to the end-of-file address in the superblock).
  std::string finish();

  /// Buffer bookkeeping shared with the C callbacks.
  struct Image {
    void* buffer = nullptr;
    std::size_t size = 0;
    std::string closed_bytes;
    bool captured = false;
  };

 private:
  const Writer& writer_;
  Image image_;
  Id file_;
};

/// Reads objects of an open file. Missing or malformed objects throw gait::DataError naming the
/// file, the path inside it and the reason.
class Reader {
 public:
  explicit Reader(std::string file_label) : label_(std::move(file_label)) {}

  /// Opens an existing file read-only. Missing → gait::NoInputError; not HDF5, truncated or
  /// corrupt → gait::DataError with that reason.
  Id open_file(const std::filesystem::path& path) const;

  bool has_link(const Place& parent, const std::string& name) const;
  bool has_attr(const Place& at, const std::string& name) const;
  Id open_group(const Place& parent, const std::string& name) const;
  Id open_dataset(const Place& parent, const std::string& name) const;

  std::string attr_string(const Place& at, const std::string& name) const;
  std::vector<std::string> attr_strings(const Place& at, const std::string& name) const;
  double attr_double(const Place& at, const std::string& name) const;
  long long attr_int(const Place& at, const std::string& name) const;
  std::vector<long long> attr_ints(const Place& at, const std::string& name) const;

  struct Array {
    std::vector<hsize_t> dims;
    std::vector<double> data;  ///< row-major
  };
  /// Reads a numeric dataset (any integer or float type) as doubles.
  Array doubles(const Place& dataset) const;
  Eigen::VectorXd vector(const Place& dataset) const;
  Eigen::MatrixXd matrix(const Place& dataset) const;
  Eigen::VectorXcd complex_vector(const Place& dataset) const;
  std::string text(const Place& dataset) const;

  [[noreturn]] void fail(const std::string& path, const std::string& what) const;
  const std::string& label() const { return label_; }

 private:
  std::string label_;
};

/// The unit shared by all entries, "mixed" if they differ, "" for none.
std::string common_unit(const std::vector<std::string>& units);

}  // namespace gait::io::h5
