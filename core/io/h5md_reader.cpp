#include "core/io/h5md_reader.hpp"

#include <algorithm>
#include <stdexcept>
#include <string>

#include "core/io/h5_handle.hpp"

namespace shaker::io {

namespace {
[[maybe_unused]] const bool kNoShutdownAtExit = h5::no_shutdown_at_exit();
}  // namespace

namespace {

using h5::Handle;

std::string attr_path(const std::string& obj, const std::string& name) {
  return obj + "@" + name;
}

/// Number of elements of a dataspace (1 for scalar), and its dimensions.
hsize_t extent(hid_t space, const std::string& file, const std::string& obj,
               std::vector<hsize_t>* dims_out) {
  const int rank = h5::check(H5Sget_simple_extent_ndims(space), file, obj, "cannot get rank of");
  std::vector<hsize_t> dims(static_cast<std::size_t>(rank));
  h5::check(H5Sget_simple_extent_dims(space, dims.data(), nullptr), file, obj,
            "cannot get shape of");
  hsize_t n = H5Sget_simple_extent_type(space) == H5S_NULL ? 0 : 1;
  for (hsize_t d : dims) n *= d;
  if (dims_out != nullptr) *dims_out = std::move(dims);
  return n;
}

/// Reads `n` strings from a dataset (is_attr = false) or attribute of string type `ftype`.
std::vector<std::string> read_strings(hid_t obj, bool is_attr, hid_t ftype, hsize_t n,
                                      const std::string& file, const std::string& where) {
  if (H5Tget_class(ftype) != H5T_STRING)
    throw std::runtime_error("H5MD: '" + where + "' in file '" + file + "' is not a string");
  std::vector<std::string> out;
  out.reserve(n);
  const htri_t is_vlen =
      h5::check(H5Tis_variable_str(ftype), file, where, "cannot inspect type of");
  if (is_vlen > 0) {
    Handle mtype = h5::vlen_string_type(file, where);
    h5::check(H5Tset_cset(mtype.get(), H5Tget_cset(ftype)), file, where, "cannot read");
    std::vector<char*> ptrs(n, nullptr);
    const herr_t st = is_attr
                          ? H5Aread(obj, mtype.get(), ptrs.data())
                          : H5Dread(obj, mtype.get(), H5S_ALL, H5S_ALL, H5P_DEFAULT, ptrs.data());
    if (st < 0) {
      for (char* p : ptrs)
        if (p != nullptr) H5free_memory(p);
      h5::fail(file, where, "cannot read");
    }
    for (char* p : ptrs) {
      out.emplace_back(p != nullptr ? p : "");
      if (p != nullptr) H5free_memory(p);
    }
  } else {
    const std::size_t size = H5Tget_size(ftype);
    if (size == 0) h5::fail(file, where, "cannot get string size of");
    Handle mtype = h5::type_handle(H5Tcopy(ftype), file, where, "cannot read");
    std::vector<char> buf(size * n + 1, '\0');
    const herr_t st = is_attr
                          ? H5Aread(obj, mtype.get(), buf.data())
                          : H5Dread(obj, mtype.get(), H5S_ALL, H5S_ALL, H5P_DEFAULT, buf.data());
    if (st < 0) h5::fail(file, where, "cannot read");
    const bool spacepad = H5Tget_strpad(ftype) == H5T_STR_SPACEPAD;
    for (hsize_t i = 0; i < n; ++i) {
      const char* s = buf.data() + i * size;
      std::size_t len = 0;
      while (len < size && s[len] != '\0') ++len;
      if (spacepad)
        while (len > 0 && s[len - 1] == ' ') --len;
      out.emplace_back(s, len);
    }
  }
  return out;
}

/// The numbers of attribute `name` of object `p` in `file`, read as `mem_type` (T).
template <class T>
std::vector<T> read_numeric_attribute(hid_t file, const std::string& file_name, const std::string& p,
                                      const std::string& name, hid_t mem_type, const char* what) {
  const std::string where = attr_path(p, name);
  Handle a = h5::attr_handle(
      H5Aopen_by_name(file, p.c_str(), name.c_str(), H5P_DEFAULT, H5P_DEFAULT), file_name, where,
      "cannot open attribute");
  Handle space = h5::space_handle(H5Aget_space(a.get()), file_name, where, "cannot get space of");
  const hsize_t n = extent(space.get(), file_name, where, nullptr);
  std::vector<T> out(n);
  if (n > 0)
    h5::check(H5Aread(a.get(), mem_type, out.data()), file_name, where,
              std::string("cannot read attribute as ") + what);
  return out;
}

}  // namespace

struct H5mdReader::File {
  Handle id;
};

H5mdReader::H5mdReader(const std::string& path) : path_(path), file_(std::make_unique<File>()) {
  h5::silence_errors();
  file_->id = h5::file_handle(H5Fopen(path_.c_str(), H5F_ACC_RDONLY, H5P_DEFAULT), path_,
                              "cannot open file");
}

H5mdReader::~H5mdReader() = default;
H5mdReader::H5mdReader(H5mdReader&&) noexcept = default;
H5mdReader& H5mdReader::operator=(H5mdReader&&) noexcept = default;

std::string H5mdReader::resolve(const std::string& object_path) const {
  std::string p = h5::normalize_path(object_path);
  // Files written before /results: the ensemble results were under /observables.
  if (p.rfind("/results", 0) == 0 && (p.size() == 8 || p[8] == '/') &&
      !h5::path_exists(file_->id.get(), path_, p)) {
    const std::string old = "/observables" + p.substr(8);
    if (!h5::path_exists(file_->id.get(), path_, "/h5md/modules/units") &&
        h5::path_exists(file_->id.get(), path_, old))
      return old;
  }
  return p;
}

bool H5mdReader::exists(const std::string& object_path) const {
  return h5::path_exists(file_->id.get(), path_, resolve(object_path));
}

std::vector<double> H5mdReader::read_doubles(const std::string& dataset_path,
                                             std::vector<std::size_t>* shape) const {
  const std::string p = resolve(dataset_path);
  Handle d = h5::dataset_handle(H5Dopen2(file_->id.get(), p.c_str(), H5P_DEFAULT), path_, p,
                                "cannot open dataset");
  Handle space = h5::space_handle(H5Dget_space(d.get()), path_, p, "cannot get space of");
  std::vector<hsize_t> dims;
  const hsize_t n = extent(space.get(), path_, p, &dims);
  std::vector<double> out(n);
  if (n > 0)
    h5::check(H5Dread(d.get(), H5T_NATIVE_DOUBLE, H5S_ALL, H5S_ALL, H5P_DEFAULT, out.data()), path_,
              p, "cannot read dataset as double");
  if (shape != nullptr) shape->assign(dims.begin(), dims.end());
  return out;
}

std::vector<std::int64_t> H5mdReader::read_ints(const std::string& dataset_path) const {
  const std::string p = resolve(dataset_path);
  Handle d = h5::dataset_handle(H5Dopen2(file_->id.get(), p.c_str(), H5P_DEFAULT), path_, p,
                                "cannot open dataset");
  Handle space = h5::space_handle(H5Dget_space(d.get()), path_, p, "cannot get space of");
  const hsize_t n = extent(space.get(), path_, p, nullptr);
  std::vector<std::int64_t> out(n);
  if (n > 0)
    h5::check(H5Dread(d.get(), H5T_NATIVE_INT64, H5S_ALL, H5S_ALL, H5P_DEFAULT, out.data()), path_,
              p, "cannot read dataset as int64");
  return out;
}

std::string H5mdReader::read_string(const std::string& dataset_path) const {
  const std::string p = resolve(dataset_path);
  Handle d = h5::dataset_handle(H5Dopen2(file_->id.get(), p.c_str(), H5P_DEFAULT), path_, p,
                                "cannot open dataset");
  Handle space = h5::space_handle(H5Dget_space(d.get()), path_, p, "cannot get space of");
  const hsize_t n = extent(space.get(), path_, p, nullptr);
  if (n != 1)
    throw std::runtime_error("H5MD: dataset '" + p + "' in file '" + path_ + "' holds " +
                             std::to_string(n) + " strings, expected one");
  Handle type = h5::type_handle(H5Dget_type(d.get()), path_, p, "cannot get type of");
  return read_strings(d.get(), false, type.get(), 1, path_, p).front();
}

std::vector<std::string> H5mdReader::read_strings_attribute(const std::string& object_path,
                                                            const std::string& name) const {
  const std::string p = resolve(object_path);
  const std::string where = attr_path(p, name);
  Handle a = h5::attr_handle(
      H5Aopen_by_name(file_->id.get(), p.c_str(), name.c_str(), H5P_DEFAULT, H5P_DEFAULT), path_,
      where, "cannot open attribute");
  Handle space = h5::space_handle(H5Aget_space(a.get()), path_, where, "cannot get space of");
  const hsize_t n = extent(space.get(), path_, where, nullptr);
  Handle type = h5::type_handle(H5Aget_type(a.get()), path_, where, "cannot get type of");
  return read_strings(a.get(), true, type.get(), n, path_, where);
}

std::string H5mdReader::read_string_attribute(const std::string& object_path,
                                              const std::string& name) const {
  auto v = read_strings_attribute(object_path, name);
  if (v.size() != 1)
    throw std::runtime_error(
        "H5MD: attribute '" + attr_path(h5::normalize_path(object_path), name) + "' in file '" +
        path_ + "' holds " + std::to_string(v.size()) + " strings, expected one");
  return v.front();
}

std::vector<std::int64_t> H5mdReader::read_ints_attribute(const std::string& object_path,
                                                          const std::string& name) const {
  return read_numeric_attribute<std::int64_t>(file_->id.get(), path_, resolve(object_path), name,
                                              H5T_NATIVE_INT64, "int64");
}

std::vector<double> H5mdReader::read_doubles_attribute(const std::string& object_path,
                                                       const std::string& name) const {
  return read_numeric_attribute<double>(file_->id.get(), path_, resolve(object_path), name,
                                        H5T_NATIVE_DOUBLE, "double");
}

double H5mdReader::read_double_attribute(const std::string& object_path,
                                         const std::string& name) const {
  const std::string p = resolve(object_path);
  const std::string where = attr_path(p, name);
  Handle a = h5::attr_handle(
      H5Aopen_by_name(file_->id.get(), p.c_str(), name.c_str(), H5P_DEFAULT, H5P_DEFAULT), path_,
      where, "cannot open attribute");
  Handle space = h5::space_handle(H5Aget_space(a.get()), path_, where, "cannot get space of");
  const hsize_t n = extent(space.get(), path_, where, nullptr);
  if (n != 1)
    throw std::runtime_error("H5MD: attribute '" + where + "' in file '" + path_ + "' holds " +
                             std::to_string(n) + " values, expected one");
  double v = 0.0;
  h5::check(H5Aread(a.get(), H5T_NATIVE_DOUBLE, &v), path_, where,
            "cannot read attribute as double");
  return v;
}

bool H5mdReader::has_attribute(const std::string& object_path, const std::string& name) const {
  const std::string p = resolve(object_path);
  const htri_t r =
      h5::check(H5Aexists_by_name(file_->id.get(), p.c_str(), name.c_str(), H5P_DEFAULT), path_,
                attr_path(p, name), "cannot look up attribute");
  return r > 0;
}

bool H5mdReader::is_group(const std::string& object_path) const {
  const std::string p = resolve(object_path);
  if (!exists(p)) return false;
  Handle obj = h5::object_handle(H5Oopen(file_->id.get(), p.c_str(), H5P_DEFAULT), path_, p,
                                 "cannot open object");
  return H5Iget_type(obj.get()) == H5I_GROUP;
}

std::vector<std::string> H5mdReader::list(const std::string& group_path) const {
  const std::string p = resolve(group_path);
  Handle g = h5::group_handle(H5Gopen2(file_->id.get(), p.c_str(), H5P_DEFAULT), path_, p,
                              "cannot open group");
  H5G_info_t info;
  h5::check(H5Gget_info(g.get(), &info), path_, p, "cannot get info of group");
  std::vector<std::string> names;
  names.reserve(info.nlinks);
  for (hsize_t i = 0; i < info.nlinks; ++i) {
    const ssize_t len = h5::check(
        H5Lget_name_by_idx(g.get(), ".", H5_INDEX_NAME, H5_ITER_INC, i, nullptr, 0, H5P_DEFAULT),
        path_, p, "cannot list group");
    std::string name(static_cast<std::size_t>(len) + 1, '\0');
    h5::check(H5Lget_name_by_idx(g.get(), ".", H5_INDEX_NAME, H5_ITER_INC, i, name.data(),
                                 name.size(), H5P_DEFAULT),
              path_, p, "cannot list group");
    name.resize(static_cast<std::size_t>(len));
    names.push_back(std::move(name));
  }
  return names;
}

std::vector<std::string> H5mdReader::list_attributes(const std::string& object_path) const {
  const std::string p = resolve(object_path);
  Handle obj = h5::object_handle(H5Oopen(file_->id.get(), p.c_str(), H5P_DEFAULT), path_, p,
                                 "cannot open object");
  std::vector<std::string> names;
  auto cb = [](hid_t, const char* name, const H5A_info_t*, void* data) -> herr_t {
    static_cast<std::vector<std::string>*>(data)->emplace_back(name);
    return 0;
  };
  hsize_t idx = 0;
  h5::check(H5Aiterate2(obj.get(), H5_INDEX_NAME, H5_ITER_INC, &idx, cb, &names), path_, p,
            "cannot list attributes of");
  return names;
}

}  // namespace shaker::io
