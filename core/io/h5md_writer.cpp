#include "core/io/h5md_writer.hpp"

#include <algorithm>
#include <cctype>
#include <cmath>
#include <cstdlib>
#include <filesystem>
#include <exception>
#include <functional>
#include <mutex>
#include <numeric>
#include <stdexcept>
#include <string>
#include <system_error>
#include <type_traits>

#include "core/io/h5_handle.hpp"

#if defined(__unix__) || defined(__APPLE__)
#include <fcntl.h>
#include <unistd.h>
#endif

namespace shaker::io {

namespace {

using h5::Handle;

[[maybe_unused]] const bool kNoShutdownAtExit = h5::no_shutdown_at_exit();

/// The last partial .tmp a failing writer removed (reported by the command line).
std::mutex discarded_mutex;
std::string discarded_path;

constexpr hsize_t kTargetChunkElems = 4096;  // ~32 KiB of doubles per chunk
constexpr hsize_t kMaxChunkRows = 1024;
constexpr const char* kUnitSystem =
    "reduced units: sigma (sphere diameter, length), m (sphere mass), g (gravitational "
    "acceleration) are 1; tau0 = sqrt(sigma / g) is the unit of time. Unit symbols: sigma, "
    "tau0, m; particle positions, velocities and box edges are in sigma, sigma tau0-1, sigma "
    "and carry no unit attribute (docs/visualize.md, 'The output file')";
constexpr const char* kStepDefinition =
    "time in ticks of 1e-6 tau0 (step = round(time / 1e-6)): one clock for every element of the "
    "file, so that equal steps are equal times (an event-driven run has no integration step)";

/// Best-effort fsync of a file or directory so that a rename after it is durable.
void sync_path(const std::string& path) {
#if defined(__unix__) || defined(__APPLE__)
  const int fd = ::open(path.c_str(), O_RDONLY);
  if (fd >= 0) {
    (void)::fsync(fd);
    (void)::close(fd);
  }
#else
  (void)path;
#endif
}

std::string join(const std::string& parent, const std::string& child) {
  return parent == "/" ? "/" + child : parent + "/" + child;
}

/// Rejects empty names / names with empty path components ("a//b", "/a", "a/").
void require_name(const std::string& name, const char* what, bool allow_slash) {
  if (name.empty()) throw std::invalid_argument(std::string("H5mdWriter: empty ") + what);
  if (!allow_slash && name.find('/') != std::string::npos)
    throw std::invalid_argument(std::string("H5mdWriter: ") + what + " '" + name +
                                "' must not contain '/'");
  if (allow_slash &&
      (name.front() == '/' || name.back() == '/' || name.find("//") != std::string::npos))
    throw std::invalid_argument(std::string("H5mdWriter: ") + what + " '" + name +
                                "' has an empty path component");
}

class Ctx {
 public:
  Ctx(hid_t file, const std::string& file_name) : file_(file), name_(file_name) {}
  hid_t file() const { return file_; }
  const std::string& name() const { return name_; }

  [[noreturn]] void fail(const std::string& obj, const std::string& what) const {
    h5::fail(name_, obj, what);
  }
  template <typename T>
  T check(T status, const std::string& obj, const std::string& what) const {
    return h5::check(status, name_, obj, what);
  }

  bool exists(const std::string& path) const { return h5::path_exists(file_, name_, path); }

  /// Opens the group at `path`, creating it and any missing parents.
  Handle ensure_group(const std::string& raw_path) const {
    const std::string path = h5::normalize_path(raw_path);
    if (exists(path))
      return h5::group_handle(H5Gopen2(file_, path.c_str(), H5P_DEFAULT), name_, path,
                              "cannot open group");
    Handle lcpl = intermediate_lcpl(path);
    return h5::group_handle(H5Gcreate2(file_, path.c_str(), lcpl.get(), H5P_DEFAULT, H5P_DEFAULT),
                            name_, path, "cannot create group");
  }

  /// Link-creation property list that creates missing intermediate groups.
  Handle intermediate_lcpl(const std::string& path) const {
    Handle lcpl = h5::plist_handle(H5Pcreate(H5P_LINK_CREATE), name_, path,
                                   "cannot create property list for");
    check(H5Pset_create_intermediate_group(lcpl.get(), 1), path, "cannot configure creation of");
    return lcpl;
  }

  /// Removes the link `path` if present (the storage is not reclaimed by HDF5).
  void remove_if_exists(const std::string& path) const {
    if (exists(path)) check(H5Ldelete(file_, path.c_str(), H5P_DEFAULT), path, "cannot delete");
  }

  // ---- attributes -------------------------------------------------------------------------
  void delete_attr_if_exists(hid_t obj, const std::string& obj_path,
                             const std::string& attr) const {
    const htri_t has =
        check(H5Aexists(obj, attr.c_str()), attr_path(obj_path, attr), "cannot look up attribute");
    if (has > 0)
      check(H5Adelete(obj, attr.c_str()), attr_path(obj_path, attr), "cannot delete attribute");
  }

  /// Scalar string attribute, fixed-length (H5MD asks for fixed-length strings in its
  /// attributes), ASCII when the text is ASCII, else UTF-8.
  void string_attr(hid_t obj, const std::string& obj_path, const std::string& attr,
                   const std::string& value) const {
    string_array_attr(obj, obj_path, attr, {value}, true);
  }

  /// String attribute of one or more fixed-length strings (each padded with NULs to the
  /// longest); `scalar` makes a scalar dataspace for one string.
  void string_array_attr(hid_t obj, const std::string& obj_path, const std::string& attr,
                         const std::vector<std::string>& values, bool scalar = false) const {
    const std::string where = attr_path(obj_path, attr);
    delete_attr_if_exists(obj, obj_path, attr);
    std::size_t width = 1;
    bool ascii = true;
    for (const auto& v : values) {
      width = std::max(width, v.size());
      for (unsigned char c : v) ascii = ascii && c < 128;
    }
    Handle type = h5::type_handle(H5Tcopy(H5T_C_S1), name_, where, "cannot create string type for");
    check(H5Tset_size(type.get(), width), where, "cannot create string type for");
    check(H5Tset_strpad(type.get(), H5T_STR_NULLPAD), where, "cannot create string type for");
    check(H5Tset_cset(type.get(), ascii ? H5T_CSET_ASCII : H5T_CSET_UTF8), where,
          "cannot create string type for");
    const hsize_t n = values.size();
    Handle space = h5::space_handle(
        scalar && n == 1 ? H5Screate(H5S_SCALAR) : H5Screate_simple(1, &n, nullptr), name_, where,
        "cannot create space for");
    Handle a = h5::attr_handle(
        H5Acreate2(obj, attr.c_str(), type.get(), space.get(), H5P_DEFAULT, H5P_DEFAULT), name_,
        where, "cannot create attribute");
    std::vector<char> buf(width * n, '\0');
    for (std::size_t i = 0; i < n; ++i) std::copy(values[i].begin(), values[i].end(), buf.begin() + i * width);
    check(H5Awrite(a.get(), type.get(), buf.data()), where, "cannot write attribute");
  }

  /// The `unit` attribute in the syntax of the H5MD units module (h5md_unit()).
  void unit_attr(hid_t obj, const std::string& obj_path, const std::string& unit) const {
    if (unit.empty()) return;
    std::string u;
    try {
      u = h5md_unit(unit);
    } catch (const std::invalid_argument& e) {
      throw std::invalid_argument("H5mdWriter: unit of '" + obj_path + "': " + e.what());
    }
    string_attr(obj, obj_path, "unit", u);
  }

  /// Numeric attribute of any length (scalar for one value when `scalar`), int64 or double.
  void int64_attr(hid_t obj, const std::string& obj_path, const std::string& attr,
                  const std::vector<std::int64_t>& values, bool scalar) const {
    const std::string where = attr_path(obj_path, attr);
    delete_attr_if_exists(obj, obj_path, attr);
    const hsize_t n = values.size();
    Handle space =
        h5::space_handle(scalar ? H5Screate(H5S_SCALAR) : H5Screate_simple(1, &n, nullptr), name_,
                         where, "cannot create space for");
    Handle a = h5::attr_handle(
        H5Acreate2(obj, attr.c_str(), H5T_STD_I64LE, space.get(), H5P_DEFAULT, H5P_DEFAULT), name_,
        where, "cannot create attribute");
    if (n > 0) check(H5Awrite(a.get(), H5T_NATIVE_INT64, values.data()), where, "cannot write attribute");
  }
  void doubles_attr(hid_t obj, const std::string& obj_path, const std::string& attr,
                    const std::vector<double>& values) const {
    const std::string where = attr_path(obj_path, attr);
    delete_attr_if_exists(obj, obj_path, attr);
    const hsize_t n = values.size();
    Handle space = h5::space_handle(H5Screate_simple(1, &n, nullptr), name_, where,
                                    "cannot create space for");
    Handle a = h5::attr_handle(
        H5Acreate2(obj, attr.c_str(), H5T_IEEE_F64LE, space.get(), H5P_DEFAULT, H5P_DEFAULT), name_,
        where, "cannot create attribute");
    if (n > 0) check(H5Awrite(a.get(), H5T_NATIVE_DOUBLE, values.data()), where, "cannot write attribute");
  }
  /// Boolean attribute as the HDF5 enum {FALSE = 0, TRUE = 1} over int8 (read as bool by h5py).
  void bool_attr(hid_t obj, const std::string& obj_path, const std::string& attr, bool value) const {
    const std::string where = attr_path(obj_path, attr);
    delete_attr_if_exists(obj, obj_path, attr);
    Handle type = h5::type_handle(H5Tenum_create(H5T_NATIVE_INT8), name_, where, "cannot create type for");
    const std::int8_t f = 0, t = 1;
    check(H5Tenum_insert(type.get(), "FALSE", &f), where, "cannot create type for");
    check(H5Tenum_insert(type.get(), "TRUE", &t), where, "cannot create type for");
    Handle space = h5::space_handle(H5Screate(H5S_SCALAR), name_, where, "cannot create space for");
    Handle a = h5::attr_handle(
        H5Acreate2(obj, attr.c_str(), type.get(), space.get(), H5P_DEFAULT, H5P_DEFAULT), name_,
        where, "cannot create attribute");
    const std::int8_t v = value ? 1 : 0;
    check(H5Awrite(a.get(), type.get(), &v), where, "cannot write attribute");
  }

  void int_attr(hid_t obj, const std::string& obj_path, const std::string& attr,
                const std::vector<int>& values, bool scalar) const {
    const std::string where = attr_path(obj_path, attr);
    delete_attr_if_exists(obj, obj_path, attr);
    const hsize_t n = values.size();
    Handle space =
        h5::space_handle(scalar ? H5Screate(H5S_SCALAR) : H5Screate_simple(1, &n, nullptr), name_,
                         where, "cannot create space for");
    Handle a = h5::attr_handle(
        H5Acreate2(obj, attr.c_str(), H5T_STD_I32LE, space.get(), H5P_DEFAULT, H5P_DEFAULT), name_,
        where, "cannot create attribute");
    check(H5Awrite(a.get(), H5T_NATIVE_INT, values.data()), where, "cannot write attribute");
  }

  void double_attr(hid_t obj, const std::string& obj_path, const std::string& attr,
                   double value) const {
    const std::string where = attr_path(obj_path, attr);
    delete_attr_if_exists(obj, obj_path, attr);
    Handle space = h5::space_handle(H5Screate(H5S_SCALAR), name_, where, "cannot create space for");
    Handle a = h5::attr_handle(
        H5Acreate2(obj, attr.c_str(), H5T_IEEE_F64LE, space.get(), H5P_DEFAULT, H5P_DEFAULT), name_,
        where, "cannot create attribute");
    check(H5Awrite(a.get(), H5T_NATIVE_DOUBLE, &value), where, "cannot write attribute");
  }

  // ---- datasets ---------------------------------------------------------------------------
  /// Creates a fixed-size (contiguous) double dataset `path` and writes `data` into it.
  void new_double_dataset(const std::string& path, const std::vector<hsize_t>& dims,
                          const double* data, const std::string& unit) const {
    Handle space =
        dims.empty()
            ? h5::space_handle(H5Screate(H5S_SCALAR), name_, path, "cannot create space for")
            : h5::space_handle(
                  H5Screate_simple(static_cast<int>(dims.size()), dims.data(), nullptr), name_,
                  path, "cannot create space for");
    Handle lcpl = intermediate_lcpl(path);
    Handle d = h5::dataset_handle(H5Dcreate2(file_, path.c_str(), H5T_IEEE_F64LE, space.get(),
                                             lcpl.get(), H5P_DEFAULT, H5P_DEFAULT),
                                  name_, path, "cannot create dataset");
    if (elements(dims) > 0)
      check(H5Dwrite(d.get(), H5T_NATIVE_DOUBLE, H5S_ALL, H5S_ALL, H5P_DEFAULT, data), path,
            "cannot write dataset");
    unit_attr(d.get(), path, unit);
  }

  /// Writes a double array at `path` with a unit attribute, replacing what is there: in place
  /// when a float dataset of the same shape exists (no dead space in the file), else by
  /// unlinking it and creating a new one. Throws if `path` is a group.
  void put_array(const std::string& path, const std::vector<hsize_t>& dims, const double* data,
                 const std::string& unit) const {
    if (exists(path)) {
      Handle obj =
          h5::object_handle(H5Oopen(file_, path.c_str(), H5P_DEFAULT), name_, path, "cannot open");
      if (H5Iget_type(obj.get()) != H5I_DATASET)
        throw std::runtime_error("H5MD: cannot write array '" + path + "' in file '" + name_ +
                                 "': a group of that name exists");
      Handle space = h5::space_handle(H5Dget_space(obj.get()), name_, path, "cannot get space of");
      Handle type = h5::type_handle(H5Dget_type(obj.get()), name_, path, "cannot get type of");
      const int rank = check(H5Sget_simple_extent_ndims(space.get()), path, "cannot get rank of");
      std::vector<hsize_t> old(static_cast<std::size_t>(rank));
      check(H5Sget_simple_extent_dims(space.get(), old.data(), nullptr), path,
            "cannot get shape of");
      if (old == dims && H5Tget_class(type.get()) == H5T_FLOAT &&
          H5Sget_simple_extent_type(space.get()) == (dims.empty() ? H5S_SCALAR : H5S_SIMPLE)) {
        if (elements(dims) > 0)
          check(H5Dwrite(obj.get(), H5T_NATIVE_DOUBLE, H5S_ALL, H5S_ALL, H5P_DEFAULT, data), path,
                "cannot write dataset");
        if (!unit.empty())
          unit_attr(obj.get(), path, unit);
        else
          delete_attr_if_exists(obj.get(), path, "unit");
        return;
      }
      obj.reset();
      check(H5Ldelete(file_, path.c_str(), H5P_DEFAULT), path, "cannot delete");
    }
    new_double_dataset(path, dims, data, unit);
  }

  /// Writes an int64 array at `path`, replacing what is there (the `step` of a series).
  void put_ints(const std::string& path, const std::vector<hsize_t>& dims,
                const std::int64_t* data) const {
    if (exists(path)) {  // in place when the shape is unchanged (no dead space in the file)
      Handle d = h5::dataset_handle(H5Dopen2(file_, path.c_str(), H5P_DEFAULT), name_, path,
                                    "cannot open dataset");
      Handle space = h5::space_handle(H5Dget_space(d.get()), name_, path, "cannot get space of");
      Handle type = h5::type_handle(H5Dget_type(d.get()), name_, path, "cannot get type of");
      std::vector<hsize_t> old(dims.size() + 1, 0);
      const int rank = check(H5Sget_simple_extent_ndims(space.get()), path, "cannot get rank of");
      if (rank == static_cast<int>(dims.size()) && H5Tget_class(type.get()) == H5T_INTEGER) {
        check(H5Sget_simple_extent_dims(space.get(), old.data(), nullptr), path,
              "cannot get shape of");
        old.resize(dims.size());
        if (old == dims) {
          if (elements(dims) > 0)
            check(H5Dwrite(d.get(), H5T_NATIVE_INT64, H5S_ALL, H5S_ALL, H5P_DEFAULT, data), path,
                  "cannot write dataset");
          return;
        }
      }
    }
    remove_if_exists(path);
    Handle space = h5::space_handle(
        H5Screate_simple(static_cast<int>(dims.size()), dims.data(), nullptr), name_, path,
        "cannot create space for");
    Handle lcpl = intermediate_lcpl(path);
    Handle d = h5::dataset_handle(H5Dcreate2(file_, path.c_str(), H5T_STD_I64LE, space.get(),
                                             lcpl.get(), H5P_DEFAULT, H5P_DEFAULT),
                                  name_, path, "cannot create dataset");
    if (elements(dims) > 0)
      check(H5Dwrite(d.get(), H5T_NATIVE_INT64, H5S_ALL, H5S_ALL, H5P_DEFAULT, data), path,
            "cannot write dataset");
    step_note(d.get(), path);
  }

  /// Says what `step` counts (an event-driven run has no integration step).
  void step_note(hid_t d, const std::string& path) const {
    string_attr(d, path, "definition", kStepDefinition);
  }

  /// Creates an empty extensible dataset loc/name of shape [0 x inner...], chunked.
  void new_extensible(hid_t loc, const std::string& loc_path, const std::string& dname,
                      hid_t file_type, const std::vector<hsize_t>& inner,
                      const std::string& unit) const {
    const std::string path = join(loc_path, dname);
    const int rank = static_cast<int>(inner.size()) + 1;
    std::vector<hsize_t> dims(rank, 0), maxdims(rank, H5S_UNLIMITED), chunk(rank, 1);
    const hsize_t inner_elems = std::max<hsize_t>(1, elements(inner));
    chunk[0] = std::clamp<hsize_t>(kTargetChunkElems / inner_elems, 1, kMaxChunkRows);
    for (std::size_t k = 0; k < inner.size(); ++k) {
      dims[k + 1] = inner[k];
      maxdims[k + 1] = inner[k] > 0 ? inner[k] : H5S_UNLIMITED;  // chunk dims must be >= 1
      chunk[k + 1] = std::max<hsize_t>(1, inner[k]);
    }
    Handle space = h5::space_handle(H5Screate_simple(rank, dims.data(), maxdims.data()), name_,
                                    path, "cannot create space for");
    Handle dcpl = h5::plist_handle(H5Pcreate(H5P_DATASET_CREATE), name_, path,
                                   "cannot create property list for");
    check(H5Pset_chunk(dcpl.get(), rank, chunk.data()), path, "cannot set chunking of");
    Handle d = h5::dataset_handle(H5Dcreate2(loc, dname.c_str(), file_type, space.get(),
                                             H5P_DEFAULT, dcpl.get(), H5P_DEFAULT),
                                  name_, path, "cannot create dataset");
    unit_attr(d.get(), path, unit);
  }

  /// Appends one row (shape `inner`) to the extensible dataset loc/name. If `expected_rows` is
  /// given, the dataset must hold exactly that many rows before. Returns the old row count.
  hsize_t append_row(hid_t loc, const std::string& loc_path, const std::string& dname,
                     hid_t mem_type, const void* buf, const std::vector<hsize_t>& inner,
                     const hsize_t* expected_rows) const {
    const std::string path = join(loc_path, dname);
    Handle d = h5::dataset_handle(H5Dopen2(loc, dname.c_str(), H5P_DEFAULT), name_, path,
                                  "cannot open dataset");
    const int rank = static_cast<int>(inner.size()) + 1;
    std::vector<hsize_t> dims(rank);
    {
      Handle space = h5::space_handle(H5Dget_space(d.get()), name_, path, "cannot get space of");
      const int file_rank =
          check(H5Sget_simple_extent_ndims(space.get()), path, "cannot get rank of");
      if (file_rank != rank)
        throw std::runtime_error("H5MD: dataset '" + path + "' in file '" + name_ + "' has rank " +
                                 std::to_string(file_rank) + ", expected " + std::to_string(rank));
      check(H5Sget_simple_extent_dims(space.get(), dims.data(), nullptr), path,
            "cannot get shape of");
    }
    for (std::size_t k = 0; k < inner.size(); ++k)
      if (dims[k + 1] != inner[k])
        throw std::runtime_error("H5MD: dataset '" + path + "' in file '" + name_ +
                                 "' has row size " + std::to_string(dims[k + 1]) + " in dim " +
                                 std::to_string(k + 1) + ", cannot append " +
                                 std::to_string(inner[k]));
    const hsize_t old_rows = dims[0];
    if (expected_rows != nullptr && old_rows != *expected_rows)
      throw std::runtime_error("H5MD: time-dependent element '" + loc_path + "' in file '" + name_ +
                               "' is inconsistent: '" + dname + "' has " +
                               std::to_string(old_rows) + " rows, value has " +
                               std::to_string(*expected_rows));
    dims[0] = old_rows + 1;
    check(H5Dset_extent(d.get(), dims.data()), path, "cannot extend dataset");
    Handle fspace = h5::space_handle(H5Dget_space(d.get()), name_, path, "cannot get space of");
    std::vector<hsize_t> start(rank, 0), count(rank, 1);
    start[0] = old_rows;
    for (std::size_t k = 0; k < inner.size(); ++k) count[k + 1] = inner[k];
    check(H5Sselect_hyperslab(fspace.get(), H5S_SELECT_SET, start.data(), nullptr, count.data(),
                              nullptr),
          path, "cannot select row of");
    Handle mspace = h5::space_handle(H5Screate_simple(rank, count.data(), nullptr), name_, path,
                                     "cannot create memory space for");
    check(H5Dwrite(d.get(), mem_type, mspace.get(), fspace.get(), H5P_DEFAULT, buf), path,
          "cannot write dataset");
    return old_rows;
  }

  /// Appends one sample to an H5MD time-dependent element at group `path`
  /// ({step (if step != nullptr), time, value}), creating the element on first use.
  void append_element(const std::string& raw_path, const std::int64_t* step, double time,
                      const double* value, const std::vector<hsize_t>& inner,
                      const std::string& unit, const std::string& time_unit = "tau0") const {
    const std::string path = h5::normalize_path(raw_path);
    Handle g = ensure_group(path);
    const htri_t has_value =
        check(H5Lexists(g.get(), "value", H5P_DEFAULT), join(path, "value"), "cannot look up");
    if (has_value == 0) {
      if (step != nullptr) {
        new_extensible(g.get(), path, "step", H5T_STD_I64LE, {}, "");
        Handle d = h5::dataset_handle(H5Dopen2(g.get(), "step", H5P_DEFAULT), name_,
                                      join(path, "step"), "cannot open dataset");
        step_note(d.get(), join(path, "step"));
      }
      new_extensible(g.get(), path, "time", H5T_IEEE_F64LE, {}, time_unit);
      new_extensible(g.get(), path, "value", H5T_IEEE_F64LE, inner, unit);
    }
    const hsize_t rows =
        append_row(g.get(), path, "value", H5T_NATIVE_DOUBLE, value, inner, nullptr);
    append_row(g.get(), path, "time", H5T_NATIVE_DOUBLE, &time, {}, &rows);
    if (step != nullptr) append_row(g.get(), path, "step", H5T_NATIVE_INT64, step, {}, &rows);
  }

  static hsize_t elements(const std::vector<hsize_t>& dims) {
    return std::accumulate(dims.begin(), dims.end(), hsize_t{1}, std::multiplies<>());
  }
  static std::string attr_path(const std::string& obj_path, const std::string& attr) {
    return obj_path + "@" + attr;
  }

 private:
  hid_t file_;
  const std::string& name_;
};

}  // namespace

struct H5mdWriter::File {
  std::string name;  // the .tmp path, for messages
  Handle id;
  bool close_failed = false;
};

H5mdWriter::H5mdWriter(std::string final_path, bool overwrite, std::string creator,
                       std::string creator_version)
    : final_path_(std::move(final_path)), overwrite_(overwrite) {
  if (final_path_.empty()) throw std::invalid_argument("H5mdWriter: empty output path");
  h5::silence_errors();
  std::error_code ec;
  if (std::filesystem::is_directory(final_path_, ec) ||
      (!final_path_.empty() && final_path_.back() == '/'))
    throw std::runtime_error("output '" + final_path_ +
                             "' is a directory: give a file name (e.g. '" +
                             (std::filesystem::path(final_path_) / "run.h5").lexically_normal().string() +
                             "')");
  if (!overwrite_ && std::filesystem::exists(final_path_, ec))
    throw std::runtime_error("output file '" + final_path_ +
                             "' already exists; pass --overwrite to replace it");
  uncaught_at_open_ = std::uncaught_exceptions();

  auto f = std::make_unique<File>();
  f->name = tmp_path();
  Handle fapl = h5::plist_handle(H5Pcreate(H5P_FILE_ACCESS), f->name, "/",
                                 "cannot create file access property list for");
  h5::check(H5Pset_fclose_degree(fapl.get(), H5F_CLOSE_STRONG), f->name, "/",
            "cannot configure file access of");
#if H5_VERSION_GE(1, 10, 2)
  // File format of HDF5 1.8 (superblock v2, recommended by H5MD): readable by HDF5 >= 1.8.
  h5::check(H5Pset_libver_bounds(fapl.get(), H5F_LIBVER_V18, H5F_LIBVER_V18), f->name, "/",
            "cannot configure file format of");
#endif
  f->id = h5::file_handle(H5Fcreate(f->name.c_str(), H5F_ACC_TRUNC, H5P_DEFAULT, fapl.get()),
                          f->name, "cannot create file");
  file_ = std::move(f);

  // H5MD 1.1 root metadata.
  const Ctx ctx(file_->id.get(), file_->name);
  {
    Handle g = ctx.ensure_group("/h5md");
    ctx.int_attr(g.get(), "/h5md", "version", {1, 1}, false);
  }
  {
    Handle g = ctx.ensure_group("/h5md/creator");
    ctx.string_attr(g.get(), "/h5md/creator", "name", creator);
    ctx.string_attr(g.get(), "/h5md/creator", "version", creator_version);
  }
  {
    // H5MD units module 1.0.0: unit attributes follow its syntax ("sigma tau0-1"); the system
    // is shaker's reduced units.
    Handle g = ctx.ensure_group("/h5md/modules/units");
    ctx.int_attr(g.get(), "/h5md/modules/units", "version", {1, 0}, false);
    ctx.string_attr(g.get(), "/h5md/modules/units", "system", "reduced");
    ctx.string_attr(g.get(), "/h5md/modules/units", "definition", kUnitSystem);
  }
  {
    Handle g = ctx.ensure_group("/h5md/author");
    const char* user = std::getenv("USER");
    ctx.string_attr(g.get(), "/h5md/author", "name",
                    (user != nullptr && user[0] != '\0') ? user : "shaker user");
  }
}

H5mdWriter::H5mdWriter(std::string existing_path, Update)
    : final_path_(std::move(existing_path)), overwrite_(true) {
  if (final_path_.empty()) throw std::invalid_argument("H5mdWriter: empty output path");
  h5::silence_errors();
  std::error_code ec;
  if (!std::filesystem::is_regular_file(final_path_, ec))
    throw std::runtime_error("cannot update '" + final_path_ + "': no such file");
  if (H5Fis_hdf5(final_path_.c_str()) <= 0) {
    (void)h5::error_detail();
    throw std::runtime_error("cannot update '" + final_path_ + "': not an HDF5 file");
  }
  auto f = std::make_unique<File>();
  f->name = tmp_path();
  std::filesystem::copy_file(final_path_, f->name, std::filesystem::copy_options::overwrite_existing,
                             ec);
  if (ec)
    throw std::runtime_error("cannot copy '" + final_path_ + "' to '" + f->name +
                             "': " + ec.message());
  Handle fapl = h5::plist_handle(H5Pcreate(H5P_FILE_ACCESS), f->name, "/",
                                 "cannot create file access property list for");
  h5::check(H5Pset_fclose_degree(fapl.get(), H5F_CLOSE_STRONG), f->name, "/",
            "cannot configure file access of");
  f->id = h5::file_handle(H5Fopen(f->name.c_str(), H5F_ACC_RDWR, fapl.get()), f->name,
                          "cannot open file for update");
  file_ = std::move(f);
}

void H5mdWriter::copy_object(const std::string& source_file, const std::string& raw_path) {
  File& f = open_file("copy_object");
  const std::string path = h5::normalize_path(raw_path);
  const Ctx ctx(f.id.get(), f.name);
  if (ctx.exists(path))
    throw std::runtime_error("H5MD: cannot copy '" + path + "' into '" + f.name +
                             "': it exists already");
  Handle src = h5::file_handle(H5Fopen(source_file.c_str(), H5F_ACC_RDONLY, H5P_DEFAULT),
                               source_file, "cannot open file");
  if (!h5::path_exists(src.get(), source_file, path))
    throw std::runtime_error("H5MD: no object '" + path + "' in file '" + source_file + "'");
  Handle lcpl = ctx.intermediate_lcpl(path);
  ctx.check(H5Ocopy(src.get(), path.c_str(), f.id.get(), path.c_str(), H5P_DEFAULT, lcpl.get()),
            path, "cannot copy from '" + source_file + "'");
}

void H5mdWriter::create_group(const std::string& raw_path) {
  File& f = open_file("create_group");
  const Ctx ctx(f.id.get(), f.name);
  Handle g = ctx.ensure_group(raw_path);
}

void H5mdWriter::remove(const std::string& raw_path) {
  File& f = open_file("remove");
  const Ctx ctx(f.id.get(), f.name);
  ctx.remove_if_exists(h5::normalize_path(raw_path));
}

H5mdWriter::~H5mdWriter() {
  if (!file_) return;
  // Destroyed by an exception (the run failed after the output was opened): the partial file
  // is removed, unless keep_partial(); otherwise (not finalized, no failure) it is closed,
  // flushing what HDF5 buffered, and the .tmp file is left for inspection.
  const bool failing = std::uncaught_exceptions() > uncaught_at_open_;
  (void)file_->id.close();
  if (failing && !keep_partial_) {
    std::error_code ec;
    if (std::filesystem::remove(tmp_path(), ec)) {
      const std::lock_guard<std::mutex> lock(discarded_mutex);
      discarded_path = tmp_path();
    }
  }
}

std::string H5mdWriter::take_discarded() {
  const std::lock_guard<std::mutex> lock(discarded_mutex);
  return std::exchange(discarded_path, std::string());
}

H5mdWriter::File& H5mdWriter::open_file(const char* op) {
  if (finalized_ || !file_ || !file_->id)
    throw std::logic_error(std::string("H5mdWriter::") + op + " on '" + final_path_ +
                           "' after finalize()");
  return *file_;
}

void H5mdWriter::write_parameters(const std::string& scene_toml,
                                  const std::vector<std::pair<std::string, std::string>>& flat) {
  std::vector<std::pair<std::string, ParameterValue>> typed;
  for (const auto& [k, v] : flat) typed.emplace_back(k, v);
  write_parameters(scene_toml, typed);
}

void H5mdWriter::write_parameters(const std::string& scene_toml,
                                  const std::vector<std::pair<std::string, ParameterValue>>& flat) {
  File& f = open_file("write_parameters");
  const Ctx ctx(f.id.get(), f.name);
  Handle root = ctx.ensure_group("/parameters");
  {
    const std::string path = "/parameters/scene_toml";
    ctx.remove_if_exists(path);
    Handle type = h5::vlen_string_type(f.name, path);
    Handle space = h5::space_handle(H5Screate(H5S_SCALAR), f.name, path, "cannot create space for");
    Handle d = h5::dataset_handle(H5Dcreate2(root.get(), "scene_toml", type.get(), space.get(),
                                             H5P_DEFAULT, H5P_DEFAULT, H5P_DEFAULT),
                                  f.name, path, "cannot create dataset");
    const char* cstr = scene_toml.c_str();
    ctx.check(H5Dwrite(d.get(), type.get(), H5S_ALL, H5S_ALL, H5P_DEFAULT, &cstr), path,
              "cannot write dataset");
  }
  for (const auto& [key, value] : flat) {
    if (key.empty() || key.front() == '.' || key.back() == '.' ||
        key.find("..") != std::string::npos)
      throw std::invalid_argument("H5mdWriter::write_parameters: malformed key '" + key + "'");
    const std::size_t dot = key.rfind('.');
    std::string group = "/parameters";
    std::string attr = key;
    if (dot != std::string::npos) {
      std::string sub = key.substr(0, dot);
      std::replace(sub.begin(), sub.end(), '.', '/');
      group += "/" + sub;
      attr = key.substr(dot + 1);
    }
    Handle g = ctx.ensure_group(group);
    std::visit(
        [&](const auto& v) {
          using T = std::decay_t<decltype(v)>;
          if constexpr (std::is_same_v<T, std::int64_t>)
            ctx.int64_attr(g.get(), group, attr, {v}, true);
          else if constexpr (std::is_same_v<T, double>)
            ctx.double_attr(g.get(), group, attr, v);
          else if constexpr (std::is_same_v<T, bool>)
            ctx.bool_attr(g.get(), group, attr, v);
          else if constexpr (std::is_same_v<T, std::string>)
            ctx.string_attr(g.get(), group, attr, v);
          else
            ctx.doubles_attr(g.get(), group, attr, v);
        },
        value);
  }
}

void H5mdWriter::write_box(const std::string& group, const BoxSpec& box) {
  require_name(group, "particle group name", false);
  File& f = open_file("write_box");
  const Ctx ctx(f.id.get(), f.name);
  const std::string path = "/particles/" + group + "/box";
  Handle g = ctx.ensure_group(path);
  ctx.int_attr(g.get(), path, "dimension", {3}, true);
  ctx.string_array_attr(
      g.get(), path, "boundary",
      {box.periodic_x ? "periodic" : "none", box.periodic_y ? "periodic" : "none", "none"});
  boxes_[group] = box;
}

void H5mdWriter::append_snapshot(const std::string& group, std::int64_t step, double time,
                                 std::span<const double> x, std::span<const double> y,
                                 std::span<const double> z, std::span<const double> vx,
                                 std::span<const double> vy, std::span<const double> vz) {
  require_name(group, "particle group name", false);
  const std::size_t n = x.size();
  if (y.size() != n || z.size() != n || vx.size() != n || vy.size() != n || vz.size() != n)
    throw std::invalid_argument(
        "H5mdWriter::append_snapshot: x, y, z, vx, vy, vz differ in length");
  File& f = open_file("append_snapshot");
  const Ctx ctx(f.id.get(), f.name);
  const std::vector<hsize_t> inner = {n, 3};
  scratch_.resize(3 * n);
  auto interleave = [&](std::span<const double> a, std::span<const double> b,
                        std::span<const double> c) {
    for (std::size_t i = 0; i < n; ++i) {
      scratch_[3 * i] = a[i];
      scratch_[3 * i + 1] = b[i];
      scratch_[3 * i + 2] = c[i];
    }
  };
  const std::string base = "/particles/" + group;
  // No unit attribute on the particle data: they are in the reduced units that
  // /h5md/modules/units declares, and MDAnalysis (2.4) refuses any unit name it does not know,
  // even when asked not to convert units; every other dataset carries its unit.
  interleave(x, y, z);
  ctx.append_element(base + "/position", &step, time, scratch_.data(), inner, "", "");
  interleave(vx, vy, vz);
  ctx.append_element(base + "/velocity", &step, time, scratch_.data(), inner, "", "");
  // The box as a time-dependent element beside the frames: edges as the 3 x 3 matrix of the
  // box vectors, which is the form MDAnalysis reads.
  auto b = boxes_.find(group);
  if (b != boxes_.end()) {
    const double e[9] = {b->second.Lx, 0, 0, 0, b->second.Ly, 0, 0, 0, b->second.Lz};
    ctx.append_element(base + "/box/edges", &step, time, e, {3, 3}, "", "");
  }
}

void H5mdWriter::append_particle_scalar(const std::string& group, const std::string& name,
                                        std::int64_t step, double time,
                                        std::span<const double> values, const std::string& unit) {
  require_name(group, "particle group name", false);
  require_name(name, "particle scalar name", false);
  File& f = open_file("append_particle_scalar");
  const Ctx ctx(f.id.get(), f.name);
  ctx.append_element("/particles/" + group + "/" + name, &step, time, values.data(),
                     {values.size()}, unit);
}

void H5mdWriter::append_observable(const std::string& name, double time, double value,
                                   const std::string& unit) {
  require_name(name, "observable name", true);
  File& f = open_file("append_observable");
  const Ctx ctx(f.id.get(), f.name);
  const std::int64_t step = step_of(time);
  ctx.append_element("/results/" + name, &step, time, &value, {}, unit);
}

void H5mdWriter::append_frame_observable(const std::string& name, std::int64_t step, double time,
                                         double value, const std::string& unit) {
  require_name(name, "observable name", false);
  File& f = open_file("append_frame_observable");
  const Ctx ctx(f.id.get(), f.name);
  ctx.append_element("/observables/" + name, &step, time, &value, {}, unit);
}

void H5mdWriter::write_observable_series(const std::string& name, std::span<const double> time,
                                         std::span<const double> value,
                                         std::span<const double> error, const std::string& unit,
                                         std::size_t columns) {
  require_name(name, "observable name", true);
  if (columns == 0 || value.size() != time.size() * columns ||
      (!error.empty() && error.size() != value.size()))
    throw std::invalid_argument("H5mdWriter::write_observable_series('" + name +
                                "'): time, value and error differ in length");
  File& f = open_file("write_observable_series");
  const Ctx ctx(f.id.get(), f.name);
  const std::string path = "/results/" + name;
  (void)ctx.ensure_group(path);
  if (error.empty()) ctx.remove_if_exists(path + "/error");
  const std::vector<hsize_t> dims = {time.size()};
  std::vector<hsize_t> vdims = dims;
  if (columns > 1) vdims.push_back(columns);
  std::vector<std::int64_t> steps(time.size());
  std::transform(time.begin(), time.end(), steps.begin(), step_of);
  ctx.put_ints(path + "/step", dims, steps.data());
  ctx.put_array(path + "/time", dims, time.data(), "tau0");
  ctx.put_array(path + "/value", vdims, value.data(), unit);
  if (!error.empty()) ctx.put_array(path + "/error", vdims, error.data(), unit);
}

void H5mdWriter::write_array(const std::string& raw_path, std::span<const double> data,
                             std::vector<std::size_t> shape, const std::string& unit) {
  const std::string path = h5::normalize_path(raw_path);
  if (path == "/") throw std::invalid_argument("H5mdWriter::write_array: empty path");
  const std::vector<hsize_t> dims(shape.begin(), shape.end());
  if (Ctx::elements(dims) != data.size())
    throw std::invalid_argument("H5mdWriter::write_array('" + path + "'): shape holds " +
                                std::to_string(Ctx::elements(dims)) + " elements, data has " +
                                std::to_string(data.size()));
  File& f = open_file("write_array");
  const Ctx ctx(f.id.get(), f.name);
  ctx.put_array(path, dims, data.data(), unit);
}

void H5mdWriter::set_attribute(const std::string& object_path, const std::string& name,
                               const std::string& value) {
  require_name(name, "attribute name", true);
  File& f = open_file("set_attribute");
  const Ctx ctx(f.id.get(), f.name);
  const std::string path = h5::normalize_path(object_path);
  Handle obj = h5::object_handle(H5Oopen(f.id.get(), path.c_str(), H5P_DEFAULT), f.name, path,
                                 "cannot open object");
  ctx.string_attr(obj.get(), path, name, value);
}

void H5mdWriter::set_attribute(const std::string& object_path, const std::string& name,
                               double value) {
  require_name(name, "attribute name", true);
  File& f = open_file("set_attribute");
  const Ctx ctx(f.id.get(), f.name);
  const std::string path = h5::normalize_path(object_path);
  Handle obj = h5::object_handle(H5Oopen(f.id.get(), path.c_str(), H5P_DEFAULT), f.name, path,
                                 "cannot open object");
  ctx.double_attr(obj.get(), path, name, value);
}

void H5mdWriter::flush() {
  File& f = open_file("flush");
  if (H5Fflush(f.id.get(), H5F_SCOPE_GLOBAL) < 0) h5::fail_file(f.name, "cannot flush file");
}

void H5mdWriter::finalize() {
  if (finalized_) return;
  if (!file_) throw std::logic_error("H5mdWriter::finalize: no open file");
  if (file_->close_failed)
    throw std::runtime_error("H5MD: closing '" + file_->name +
                             "' failed earlier; it was not renamed to '" + final_path_ + "'");
  if (file_->id) {
    if (file_->id.close() < 0) {
      file_->close_failed = true;
      h5::fail_file(file_->name, "cannot close file");
    }
  }
  const std::string tmp = tmp_path();
  sync_path(tmp);
  std::error_code ec;
  if (!overwrite_ && std::filesystem::exists(final_path_, ec))
    throw std::runtime_error("output file '" + final_path_ +
                             "' appeared while writing; pass --overwrite to replace it (the data "
                             "is kept in '" +
                             tmp + "')");
  std::filesystem::rename(tmp, final_path_, ec);
  if (ec)
    throw std::runtime_error("cannot rename '" + tmp + "' to '" + final_path_ +
                             "': " + ec.message());
  const std::string dir = std::filesystem::path(final_path_).parent_path().string();
  sync_path(dir.empty() ? "." : dir);
  finalized_ = true;
  file_.reset();
}

}  // namespace shaker::io

namespace shaker::io {

std::int64_t step_of(double time) { return std::llround(time * 1e6); }

std::string h5md_unit(const std::string& raw) {
  auto fail = [&](const std::string& why) -> std::invalid_argument {
    return std::invalid_argument("unit '" + raw + "' " + why +
                                 " (expected symbols with powers, e.g. 'sigma tau0-1', "
                                 "'m sigma^2 / tau0^2', '1 / sigma')");
  };
  std::string text = raw;
  int scale = 1;
  const std::string squared = " squared";
  if (text.size() > squared.size() &&
      text.compare(text.size() - squared.size(), squared.size(), squared) == 0) {
    scale = 2;
    text.resize(text.size() - squared.size());
  }
  // Split at the one '/', if any; each side is a space-separated product of factors.
  std::string num = text, den;
  if (const auto slash = text.find('/'); slash != std::string::npos) {
    num = text.substr(0, slash);
    den = text.substr(slash + 1);
    if (den.find('/') != std::string::npos) throw fail("has more than one '/'");
  }
  std::vector<std::pair<std::string, int>> factors;  // in order of first appearance
  std::string number;
  auto add = [&](const std::string& side, int sign) {
    std::size_t i = 0;
    while (i < side.size()) {
      while (i < side.size() && side[i] == ' ') ++i;
      std::size_t j = i;
      while (j < side.size() && side[j] != ' ') ++j;
      if (j == i) break;
      std::string tok = side.substr(i, j - i);
      i = j;
      int power = 1;
      std::string sym = tok;
      if (const auto caret = tok.find('^'); caret != std::string::npos) {
        sym = tok.substr(0, caret);
        const std::string p = tok.substr(caret + 1);
        if (p.empty() || p.find_first_not_of("+-0123456789") != std::string::npos)
          throw fail("has a bad power '" + p + "'");
        power = std::stoi(p);
      } else if (const auto k = tok.find_first_of("+-"); k != std::string::npos && k > 0) {
        sym = tok.substr(0, k);
        const std::string p = tok.substr(k);
        if (p.size() < 2 || p.find_first_not_of("0123456789", 1) != std::string::npos)
          throw fail("has a bad power '" + p + "'");
        power = std::stoi(p);
      }
      if (sym.empty()) throw fail("has an empty symbol");
      if (sym.find_first_not_of("0123456789.") == std::string::npos) {  // a number
        if (sym == "1" && power == 1) continue;
        if (sign < 0 || !number.empty()) throw fail("has a numeric factor out of place");
        number = sym;
        continue;
      }
      for (char c : sym)
        if (!(std::isalnum(static_cast<unsigned char>(c)) || c == '_'))
          throw fail("has a character '" + std::string(1, c) + "' that is not part of a symbol");
      auto it = std::find_if(factors.begin(), factors.end(),
                             [&](const auto& f) { return f.first == sym; });
      if (it == factors.end())
        factors.emplace_back(sym, sign * power);
      else
        it->second += sign * power;
    }
  };
  add(num, +1);
  add(den, -1);
  std::string out = number;
  for (const auto& [sym, p0] : factors) {
    const int p = p0 * scale;
    if (p == 0) continue;
    if (!out.empty()) out += ' ';
    out += sym;
    if (p != 1) out += (p > 0 ? "+" : "") + std::to_string(p);
  }
  if (!number.empty() && scale == 2) throw fail("squares a numeric factor");
  return out.empty() ? "1" : out;
}

}  // namespace shaker::io
