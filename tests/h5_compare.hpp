#pragma once
// Compares two HDF5 files object by object (tests of exact resume): every dataset's values
// and every attribute, bit for bit, except what measures wall time (datasets named
// *wall_seconds*, and in the summary_json attribute the timing-derived keys and the
// checkpoint record, which counts sessions). Returns "" when equal, else the first difference.
#include <hdf5.h>
#include <nlohmann/json.hpp>

#include <algorithm>
#include <set>
#include <string>
#include <vector>

namespace h5cmp {

inline std::vector<std::string> object_paths(hid_t file) {
  std::vector<std::string> out;
  H5Ovisit2(
      file, H5_INDEX_NAME, H5_ITER_NATIVE,
      [](hid_t, const char* name, const H5O_info_t*, void* data) -> herr_t {
        static_cast<std::vector<std::string>*>(data)->push_back(name);
        return 0;
      },
      &out, H5O_INFO_BASIC);
  return out;
}

/// The value of a dataset or attribute as bytes (variable-length strings as their text).
inline std::string read_value(hid_t obj, bool attribute) {
  const hid_t type = attribute ? H5Aget_type(obj) : H5Dget_type(obj);
  const hid_t space = attribute ? H5Aget_space(obj) : H5Dget_space(obj);
  const hssize_t n = H5Sget_simple_extent_npoints(space);
  std::string out;
  if (H5Tget_class(type) == H5T_STRING && H5Tis_variable_str(type) > 0) {
    std::vector<char*> p(static_cast<std::size_t>(n), nullptr);
    const hid_t mem = H5Tcopy(H5T_C_S1);
    H5Tset_size(mem, H5T_VARIABLE);
    H5Tset_cset(mem, H5Tget_cset(type));
    if (attribute) H5Aread(obj, mem, p.data());
    else H5Dread(obj, mem, H5S_ALL, H5S_ALL, H5P_DEFAULT, p.data());
    for (char* s : p) {
      out += s ? s : "";
      out.push_back('\0');
    }
    H5Dvlen_reclaim(mem, space, H5P_DEFAULT, p.data());
    H5Tclose(mem);
  } else {
    const std::size_t size = H5Tget_size(type);
    out.resize(size * static_cast<std::size_t>(n));
    if (attribute) H5Aread(obj, type, out.data());
    else H5Dread(obj, type, H5S_ALL, H5S_ALL, H5P_DEFAULT, out.data());
  }
  H5Sclose(space);
  H5Tclose(type);
  return out;
}

inline std::string strip_wall_time(const std::string& text) {
  nlohmann::json j = nlohmann::json::parse(text);
  for (const char* key : {"timing", "events_per_second", "parallel_efficiency", "peak_memory_bytes",
                          "memory_per_sphere_bytes",
                          "checkpoint", "seconds_engine", "seconds_run", "seconds_sync",
                          "parallelism_note", "wall_seconds"})
    j.erase(key);
  // The engines' own clocks (the parallel engine's seconds_*, cpu_seconds_*, barrier
  // sleeps; the soft engine's step_seconds, rebuild_seconds, particle_steps_per_second).
  auto ends_with = [](const std::string& k, const std::string& e) {
    return k.size() >= e.size() && k.compare(k.size() - e.size(), e.size(), e) == 0;
  };
  for (auto it = j.begin(); it != j.end();) {
    const std::string& k = it.key();
    if (k.rfind("seconds_", 0) == 0 || k.rfind("cpu_seconds", 0) == 0 || k == "barrier_sleeps" ||
        ends_with(k, "_seconds") || ends_with(k, "per_second"))
      it = j.erase(it);
    else
      ++it;
  }
  return j.dump();
}

inline std::string attributes_of(hid_t obj, const std::string& where, std::vector<std::pair<std::string, std::string>>& out) {
  struct Ctx {
    std::vector<std::pair<std::string, std::string>>* out;
  } ctx{&out};
  H5Aiterate2(
      obj, H5_INDEX_NAME, H5_ITER_NATIVE, nullptr,
      [](hid_t o, const char* name, const H5A_info_t*, void* data) -> herr_t {
        const hid_t a = H5Aopen(o, name, H5P_DEFAULT);
        std::string v = read_value(a, true);
        H5Aclose(a);
        if (std::string(name) == "summary_json") v = strip_wall_time(v.c_str());
        static_cast<Ctx*>(data)->out->emplace_back(name, v);
        return 0;
      },
      &ctx);
  return where;
}

inline std::string compare_files(const std::string& a_path, const std::string& b_path) {
  const hid_t a = H5Fopen(a_path.c_str(), H5F_ACC_RDONLY, H5P_DEFAULT);
  const hid_t b = H5Fopen(b_path.c_str(), H5F_ACC_RDONLY, H5P_DEFAULT);
  if (a < 0 || b < 0) return "cannot open " + (a < 0 ? a_path : b_path);
  std::string diff;
  std::vector<std::string> pa = object_paths(a), pb = object_paths(b);
  std::sort(pa.begin(), pa.end());
  std::sort(pb.begin(), pb.end());
  if (pa != pb) diff = "different objects";
  for (std::size_t i = 0; diff.empty() && i < pa.size(); ++i) {
    const std::string& p = pa[i];
    const hid_t oa = H5Oopen(a, p.c_str(), H5P_DEFAULT), ob = H5Oopen(b, p.c_str(), H5P_DEFAULT);
    H5O_info_t info;
    H5Oget_info2(oa, &info, H5O_INFO_BASIC);
    if (info.type == H5O_TYPE_DATASET && p.find("wall_seconds") == std::string::npos &&
        read_value(oa, false) != read_value(ob, false))
      diff = "dataset " + p + " differs";
    std::vector<std::pair<std::string, std::string>> aa, ab;
    attributes_of(oa, p, aa);
    attributes_of(ob, p, ab);
    for (std::size_t i = 0; diff.empty() && i < std::min(aa.size(), ab.size()); ++i)
      if (aa[i] != ab[i]) diff = "attribute " + aa[i].first + " of " + p + " differs";
    if (diff.empty() && aa.size() != ab.size()) diff = "attributes of " + p + " differ";
    H5Oclose(oa);
    H5Oclose(ob);
  }
  if (diff.empty()) {
    std::vector<std::pair<std::string, std::string>> aa, ab;
    attributes_of(a, "/", aa);
    attributes_of(b, "/", ab);
    for (std::size_t i = 0; i < std::min(aa.size(), ab.size()); ++i)
      if (aa[i] != ab[i]) diff = "root attribute " + aa[i].first + " differs";
    if (diff.empty() && aa.size() != ab.size()) diff = "root attributes differ";
  }
  H5Fclose(a);
  H5Fclose(b);
  return diff;
}

}  // namespace h5cmp
