#pragma once
/// \file
/// Read-only access to an HDF5 / H5MD file written by H5mdWriter (or anything else): for the
/// tests, for `shaker analyze` and for re-running a scene from an output file
/// (/parameters/scene_toml). Paths are absolute HDF5 paths ("/results/T/value").
/// Every failure throws std::runtime_error naming the file and the object path.
/// Not thread-safe (nor is serial HDF5): use from one thread.

#include <cstddef>
#include <cstdint>
#include <memory>
#include <string>
#include <vector>

namespace shaker::io {

class H5mdReader {
 public:
  /// Opens read-only; throws naming the path if it cannot be opened (missing, not HDF5, ...).
  explicit H5mdReader(const std::string& path);
  ~H5mdReader();
  H5mdReader(H5mdReader&&) noexcept;
  H5mdReader& operator=(H5mdReader&&) noexcept;
  H5mdReader(const H5mdReader&) = delete;
  H5mdReader& operator=(const H5mdReader&) = delete;

  /// Whether a group or dataset exists at object_path ("/" always does).
  bool exists(const std::string& object_path) const;
  /// Whole numeric dataset converted to double, row-major; `shape` receives its dimensions
  /// (empty for a scalar dataset).
  std::vector<double> read_doubles(const std::string& dataset_path,
                                   std::vector<std::size_t>* shape = nullptr) const;
  /// Whole integer dataset converted to int64, row-major.
  std::vector<std::int64_t> read_ints(const std::string& dataset_path) const;
  /// Scalar (or one-element) string dataset, fixed- or variable-length.
  std::string read_string(const std::string& dataset_path) const;
  /// Scalar (or one-element) string attribute of a group or dataset.
  std::string read_string_attribute(const std::string& object_path, const std::string& name) const;
  /// Scalar (or one-element) numeric attribute converted to double.
  double read_double_attribute(const std::string& object_path, const std::string& name) const;
  /// Whether object_path exists and is a group (false for a dataset or nothing).
  bool is_group(const std::string& object_path) const;
  /// Child names of a group (links), sorted by name.
  std::vector<std::string> list(const std::string& group_path) const;

  // Additions beyond the original brief (used by the tests and useful for analysis).
  bool has_attribute(const std::string& object_path, const std::string& name) const;
  /// Attribute names of a group or dataset, sorted by name.
  std::vector<std::string> list_attributes(const std::string& object_path) const;
  /// Numeric attribute of any shape (e.g. /h5md @version = [1, 1]) converted to int64.
  std::vector<std::int64_t> read_ints_attribute(const std::string& object_path,
                                                const std::string& name) const;
  /// Numeric attribute of any shape converted to double (empty for an empty attribute).
  std::vector<double> read_doubles_attribute(const std::string& object_path,
                                             const std::string& name) const;
  /// String attribute of any shape (e.g. box @boundary), fixed- or variable-length.
  std::vector<std::string> read_strings_attribute(const std::string& object_path,
                                                  const std::string& name) const;

  const std::string& path() const { return path_; }

 private:
  /// The normalised path, or for a file of the layout before /results (no
  /// /h5md/modules/units) its /observables counterpart when that is where the object is.
  std::string resolve(const std::string& object_path) const;
  struct File;
  std::string path_;
  std::unique_ptr<File> file_;
};

}  // namespace shaker::io
