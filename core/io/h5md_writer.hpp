#pragma once
/// \file
/// Writes one simulation output file in the H5MD 1.1 layout (https://www.nongnu.org/h5md/)
/// through the HDF5 C API:
///
///   /h5md                  version = [1, 1]; /h5md/creator {name, version}; /h5md/author {name}
///   /parameters            scene_toml (string dataset: the canonical scene); one string
///                          attribute per flattened scene key ("driving.amplitude" ->
///                          /parameters/driving @amplitude)
///   /particles/<group>/box                 @dimension = 3, @boundary = [x, y, "none"], edges [3]
///   /particles/<group>/position|velocity   step [n] int64, time [n], value [n][N][3]
///   /particles/<group>/<scalar>            step [n], time [n], value [n][N]
///   /results/<name>                    time [n], value [n] (+ error [n] when written whole)
///   <any path>                             dense arrays (histograms) with @unit
///
/// Every value dataset carries a `unit` attribute; time datasets carry unit "tau0".
/// Crash safety: everything goes to `<final_path>.tmp`; finalize() closes it and renames it to
/// final_path, so final_path only ever holds a complete file (or the previous one). flush() makes
/// the data written so far survive a crash of the process (it stays in the .tmp file).
/// Errors: HDF5 failures throw std::runtime_error naming the file and object path; malformed
/// arguments (span sizes, shapes, empty names) throw std::invalid_argument.
/// Not thread-safe (nor is serial HDF5): use from one thread.

#include <cstddef>
#include <cstdint>
#include <map>
#include <memory>
#include <span>
#include <string>
#include <utility>
#include <variant>
#include <vector>

namespace shaker::io {

/// A /parameters value with its type: integer, number, boolean, string or array of numbers.
using ParameterValue = std::variant<std::int64_t, double, bool, std::string, std::vector<double>>;

struct BoxSpec {
  double Lx, Ly, Lz;
  bool periodic_x, periodic_y;
};

class H5mdWriter {
 public:
  /// Opens `final_path + ".tmp"` for writing (truncating a stale .tmp left by an earlier run).
  /// Throws std::runtime_error (message names the path and says to pass --overwrite) if
  /// final_path exists and !overwrite. Never touches an existing final_path until finalize().
  H5mdWriter(std::string final_path, bool overwrite, std::string creator,
             std::string creator_version);
  /// Refuses up front (std::runtime_error naming the path) a final_path that is a directory.
  /// Destructor, if not finalized: closes the file; when it runs because an exception
  /// unwinds (a failure after the output was opened) it removes the partial .tmp file (see
  /// take_discarded; keep_partial() keeps it), else it leaves the .tmp in place. final_path is
  /// never touched. Never throws.
  /// Tag of the update constructor.
  struct Update {};
  /// Update mode (e.g. `shaker analyze` writing /analysis back): copies an existing, complete
  /// `existing_path` to `existing_path + ".tmp"` and opens the copy read-write; finalize()
  /// renames it over the original, so the original is intact until the update is complete.
  /// Throws std::runtime_error naming the path if it is missing or not HDF5.
  H5mdWriter(std::string existing_path, Update);
  ~H5mdWriter();
  H5mdWriter(const H5mdWriter&) = delete;
  H5mdWriter& operator=(const H5mdWriter&) = delete;

  /// /parameters: dataset "scene_toml" (variable-length UTF-8 string with the canonical TOML
  /// text) plus one string attribute per flattened key: "driving.amplitude" -> group
  /// /parameters/driving, attribute "amplitude"; a key without '.' -> attribute of /parameters.
  /// Calling it again replaces scene_toml and any attribute of the same key.
  void write_parameters(const std::string& scene_toml,
                        const std::vector<std::pair<std::string, std::string>>& flat);
  /// The same with typed values: int64, double, boolean (HDF5 enum FALSE/TRUE over int8, read
  /// as bool by h5py), fixed-length string, 1-D double array.
  void write_parameters(const std::string& scene_toml,
                        const std::vector<std::pair<std::string, ParameterValue>>& flat);
  /// /particles/<group>/box with attribute dimension = 3, boundary = ["periodic"|"none"] x 3
  /// (z is "none"), dataset edges = [Lx, Ly, Lz] (unit "sigma").
  void write_box(const std::string& group, const BoxSpec& box);
  /// Appends one snapshot to the H5MD time-dependent elements /particles/<group>/position and
  /// /velocity (each: step [int64, extensible], time [double, extensible],
  /// value [extensible x N x 3], chunks of ~32 KiB, at least one snapshot). Coordinates come as
  /// separate arrays of equal length N; N must equal that of earlier snapshots of the group. Units:
  /// position "sigma", velocity "sigma/tau0".
  void append_snapshot(const std::string& group, std::int64_t step, double time,
                       std::span<const double> x, std::span<const double> y,
                       std::span<const double> z, std::span<const double> vx,
                       std::span<const double> vy, std::span<const double> vz);
  /// Appends a per-particle scalar (e.g. "voronoi_density") to
  /// /particles/<group>/<name>/{step, time, value [n x N]}; `unit` is set when created.
  void append_particle_scalar(const std::string& group, const std::string& name, std::int64_t step,
                              double time, std::span<const double> values, const std::string& unit);
  /// Appends one sample to /results/<name>/{step, time, value} (extensible 1-D; step =
  /// step_of(time)). `name` may contain '/' for nested groups. `unit` goes on value when the
  /// element is created.
  void append_observable(const std::string& name, double time, double value,
                         const std::string& unit);
  /// Appends one sample to /observables/<name>/{step, time, value}: an H5MD observable of the
  /// stored frames (same step and time as /particles/<group>/position), e.g. the temperature of
  /// each frame. /observables holds only these, one row per frame: readers such as MDAnalysis
  /// read row i of every /observables element with frame i. Ensemble results and time series on
  /// their own grids go to /results.
  void append_frame_observable(const std::string& name, std::int64_t step, double time,
                               double value, const std::string& unit);
  /// Writes a whole time series at once: /results/<name>/step [n], time [n], value [n]
  /// (+ error [n] when `error` is non-empty; then it must have as many entries as value).
  /// `columns` > 1: a vector-valued series, value [n][columns] row-major. Replaces an earlier
  /// series there.
  void write_observable_series(const std::string& name, std::span<const double> time,
                               std::span<const double> value, std::span<const double> error,
                               const std::string& unit, std::size_t columns = 1);
  /// Writes a dense double array at an absolute path (intermediate groups created), row-major
  /// with the given shape (empty shape = scalar), with a "unit" attribute. Replaces an existing
  /// dataset at that path (in place when its shape is unchanged, so repeated rewrites of a
  /// histogram do not grow the file). Throws if the path names a group.
  void write_array(const std::string& path, std::span<const double> data,
                   std::vector<std::size_t> shape, const std::string& unit);
  /// String / double attribute on an existing object path (group or dataset); replaces an
  /// existing attribute of that name.
  void set_attribute(const std::string& object_path, const std::string& name,
                     const std::string& value);
  void set_attribute(const std::string& object_path, const std::string& name, double value);
  /// Copies the object (group with everything below it, or dataset) at `object_path` of the
  /// HDF5 file `source_file` to the same path here (intermediate groups created). Throws if it
  /// is missing there or already exists here.
  void copy_object(const std::string& source_file, const std::string& object_path);
  /// Creates the group at `group_path` and any missing parents (no-op if it exists).
  void create_group(const std::string& group_path);
  /// Unlinks the object at `object_path` if it exists (HDF5 does not reclaim the space).
  void remove(const std::string& object_path);
  /// H5Fflush: data written so far survives a crash (in the .tmp file).
  void flush();
  /// Closes the file, then atomically renames .tmp -> final_path. Idempotent. Throws (leaving
  /// the .tmp file) if final_path appeared meanwhile and overwrite was not requested.
  /// Any other call after finalize() throws std::logic_error.
  void finalize();
  bool finalized() const { return finalized_; }
  /// Keep the .tmp file even when the writer is destroyed by an exception.
  void keep_partial() { keep_partial_ = true; }
  /// The path of the last partial .tmp a writer removed on failure ("" if none since the last
  /// call), for the error message of the command line.
  static std::string take_discarded();
  const std::string& path() const { return final_path_; }  ///< final path
  std::string tmp_path() const { return final_path_ + ".tmp"; }

 private:
  struct File;  // the open HDF5 file (pimpl keeps hdf5.h out of this header)
  std::string final_path_;
  bool overwrite_;
  bool finalized_ = false;
  bool keep_partial_ = false;
  int uncaught_at_open_ = 0;  ///< std::uncaught_exceptions() when opened
  std::unique_ptr<File> file_;
  std::vector<double> scratch_;  // interleaving buffer for snapshots

  std::map<std::string, BoxSpec> boxes_;  // per particle group, for the edges of each frame

  File& open_file(const char* op);
};

/// A unit in the syntax of the H5MD units module: factors separated by spaces, each a symbol
/// with an optional signed power ("sigma tau0-1", "m sigma+2 tau0-2", "sigma-2"), "1" for a
/// pure number. Accepts shaker's written forms ("sigma / tau0", "1 / sigma^2",
/// "m sigma^2 / tau0^2", "X squared"). Throws std::invalid_argument for anything else.
std::string h5md_unit(const std::string& text);

/// The `step` of an element at `time`: ticks of 1e-6 tau0, the one clock of every element of a
/// file (equal steps are equal times).
std::int64_t step_of(double time);

}  // namespace shaker::io
