#pragma once
/// \file
/// Private helpers of the H5MD writer and reader (core/io/h5md_*.cpp): move-only RAII owners of
/// HDF5 C-API identifiers, error translation (every failed HDF5 call becomes a
/// std::runtime_error naming the file and the object path, with the innermost message of the
/// HDF5 error stack) and path utilities. Not part of the public API: include only from
/// core/io/*.cpp. HDF5 (serial build) is not thread-safe: one writer/reader per thread at most,
/// and never two threads inside HDF5 at once.

#include <hdf5.h>

#include <cstddef>
#include <stdexcept>
#include <string>
#include <string_view>
#include <utility>
#include <vector>

namespace shaker::io::h5 {

/// Turns off HDF5's automatic printing of its error stack to stderr (we report errors through
/// exceptions instead). Idempotent; call before any other HDF5 call.
inline void silence_errors() {
  H5Eset_auto2(H5E_DEFAULT, nullptr, nullptr);
}

/// Keeps HDF5 from closing, at process exit, identifiers that are still open. shaker closes
/// every file it opens (RAII); what is left open at exit is a file whose close failed (a full
/// disk, a failed write), and closing that one again inside HDF5's atexit shutdown crashed the
/// process (SIGSEGV in H5F__close_cb) after the error had been reported. Effective only before
/// the library initialises: shaker calls it from a static initialiser of the writer and reader.
inline bool no_shutdown_at_exit() {
  (void)H5dont_atexit();
  return true;
}

/// The most specific message on the current HDF5 error stack (empty if none), then clears it.
inline std::string error_detail() {
  std::string detail;
  auto walk = [](unsigned n, const H5E_error2_t* err, void* data) -> herr_t {
    auto* out = static_cast<std::string*>(data);
    if (n == 0 && err != nullptr) {  // upward walk: entry 0 is the innermost (most specific) error
      if (err->desc != nullptr && err->desc[0] != '\0') *out = err->desc;
      if (err->func_name != nullptr) *out += std::string(" (in ") + err->func_name + ")";
    }
    return 0;
  };
  H5Ewalk2(H5E_DEFAULT, H5E_WALK_UPWARD, walk, &detail);
  H5Eclear2(H5E_DEFAULT);
  // A failed write or read of the file driver ("file write failed: time = ..., errno = 27,
  // error message = 'File too large', buf = ...") becomes its system message alone, on one line.
  const auto m = detail.find("error message = '");
  if (m != std::string::npos) {
    const auto from = m + 17, to = detail.find('\'', from);
    const std::string what = detail.substr(0, detail.find(':'));
    if (to != std::string::npos) detail = what + ": " + detail.substr(from, to - from);
  }
  for (char& c : detail)
    if (c == '\n') c = ' ';
  return detail;
}

/// Throws std::runtime_error "HDF5 error: <what> '<object>' in file '<file>': <detail>".
[[noreturn]] inline void fail(const std::string& file, const std::string& object,
                              const std::string& what) {
  std::string msg = "HDF5 error: " + what + " '" + object + "' in file '" + file + "'";
  const std::string detail = error_detail();
  if (!detail.empty()) msg += ": " + detail;
  throw std::runtime_error(msg);
}

/// Throws std::runtime_error "HDF5 error: <what> '<file>': <detail>" (file-level failures).
[[noreturn]] inline void fail_file(const std::string& file, const std::string& what) {
  std::string msg = "HDF5 error: " + what + " '" + file + "'";
  const std::string detail = error_detail();
  if (!detail.empty()) msg += ": " + detail;
  throw std::runtime_error(msg);
}

/// Checks an herr_t / htri_t / hid_t result (negative = failure) and returns it.
template <typename T>
inline T check(T status, const std::string& file, const std::string& object,
               const std::string& what) {
  if (status < 0) fail(file, object, what);
  return status;
}

/// Move-only owner of one HDF5 identifier; closes it with the matching H5?close function.
class Handle {
 public:
  using Closer = herr_t (*)(hid_t);
  Handle() = default;
  Handle(hid_t id, Closer closer) : id_(id), closer_(closer) {}
  ~Handle() { reset(); }
  Handle(Handle&& o) noexcept : id_(std::exchange(o.id_, H5I_INVALID_HID)), closer_(o.closer_) {}
  Handle& operator=(Handle&& o) noexcept {
    if (this != &o) {
      reset();
      id_ = std::exchange(o.id_, H5I_INVALID_HID);
      closer_ = o.closer_;
    }
    return *this;
  }
  Handle(const Handle&) = delete;
  Handle& operator=(const Handle&) = delete;

  hid_t get() const { return id_; }
  explicit operator bool() const { return id_ >= 0; }
  /// Closes now and returns the close status (0 if nothing was open).
  herr_t close() {
    herr_t status = 0;
    if (id_ >= 0 && closer_ != nullptr) status = closer_(id_);
    id_ = H5I_INVALID_HID;
    return status;
  }
  void reset() noexcept { (void)close(); }

 private:
  hid_t id_ = H5I_INVALID_HID;
  Closer closer_ = nullptr;
};

// Checked constructors: `what`/`object` name the failing operation in the exception text.
inline Handle file_handle(hid_t id, const std::string& file, const std::string& what) {
  if (id < 0) fail_file(file, what);
  return Handle(id, &H5Fclose);
}
inline Handle group_handle(hid_t id, const std::string& file, const std::string& obj,
                           const std::string& what) {
  return Handle(check(id, file, obj, what), &H5Gclose);
}
inline Handle dataset_handle(hid_t id, const std::string& file, const std::string& obj,
                             const std::string& what) {
  return Handle(check(id, file, obj, what), &H5Dclose);
}
inline Handle object_handle(hid_t id, const std::string& file, const std::string& obj,
                            const std::string& what) {
  return Handle(check(id, file, obj, what), &H5Oclose);
}
inline Handle space_handle(hid_t id, const std::string& file, const std::string& obj,
                           const std::string& what) {
  return Handle(check(id, file, obj, what), &H5Sclose);
}
inline Handle type_handle(hid_t id, const std::string& file, const std::string& obj,
                          const std::string& what) {
  return Handle(check(id, file, obj, what), &H5Tclose);
}
inline Handle attr_handle(hid_t id, const std::string& file, const std::string& obj,
                          const std::string& what) {
  return Handle(check(id, file, obj, what), &H5Aclose);
}
inline Handle plist_handle(hid_t id, const std::string& file, const std::string& obj,
                           const std::string& what) {
  return Handle(check(id, file, obj, what), &H5Pclose);
}

/// Variable-length UTF-8 C string type (the type we write all strings with).
inline Handle vlen_string_type(const std::string& file, const std::string& obj) {
  Handle t = type_handle(H5Tcopy(H5T_C_S1), file, obj, "cannot create string type for");
  check(H5Tset_size(t.get(), H5T_VARIABLE), file, obj, "cannot create string type for");
  check(H5Tset_cset(t.get(), H5T_CSET_UTF8), file, obj, "cannot create string type for");
  return t;
}

/// Splits "/a/b//c/" into {"a","b","c"}.
inline std::vector<std::string> split_path(std::string_view path) {
  std::vector<std::string> parts;
  std::size_t i = 0;
  while (i < path.size()) {
    const std::size_t j = path.find('/', i);
    const std::size_t end = (j == std::string_view::npos) ? path.size() : j;
    if (end > i) parts.emplace_back(path.substr(i, end - i));
    i = end + 1;
  }
  return parts;
}

/// Canonical absolute form: "/a/b/c" ("/" for the root).
inline std::string normalize_path(std::string_view path) {
  std::string out;
  for (const auto& p : split_path(path)) out += "/" + p;
  return out.empty() ? std::string("/") : out;
}

/// Whether every link along `path` exists and the last one resolves to an object.
inline bool path_exists(hid_t file, const std::string& file_name, const std::string& path) {
  std::string prefix;
  for (const auto& part : split_path(path)) {
    prefix += "/" + part;
    const htri_t has_link = H5Lexists(file, prefix.c_str(), H5P_DEFAULT);
    if (has_link < 0) {  // e.g. a component above is a dataset, not a group: no such path
      (void)error_detail();
      return false;
    }
    if (has_link == 0) return false;
    const htri_t has_obj = H5Oexists_by_name(file, prefix.c_str(), H5P_DEFAULT);
    if (has_obj < 0) fail(file_name, prefix, "cannot look up");
    if (has_obj == 0) return false;  // dangling soft/external link
  }
  return true;
}

}  // namespace shaker::io::h5
