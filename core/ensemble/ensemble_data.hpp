#pragma once
/// \file
/// The mergeable record of an ensemble of realizations (issue: measurements, "Ensembles").
/// Every observer reduces one realization to a few named arrays of two kinds:
///  - sum arrays: added element-wise over realizations (pair counts, sums of a series and of
///    its squares, ...);
///  - per-realization arrays: one row per realization, concatenated (seed, stream, phase,
///    tallies, rho_k(t) series, D of each realization, ...).
/// Both combine exactly over any split of the realizations into runs, so
/// `shaker merge A.h5 B.h5` equals one run with both sets of realizations (up to the rounding
/// of the order of the sums). Stored under /ensemble/<path> with attributes combine = "sum" |
/// "concatenate" and unit; ensemble means, errors and fits are always recomputed from it.

#include <cstddef>
#include <map>
#include <span>
#include <string>
#include <vector>

namespace shaker::io {
class H5mdWriter;
class H5mdReader;
}  // namespace shaker::io

namespace shaker::ensemble {

enum class Combine { sum, concatenate };

struct EnsembleArray {
  Combine combine = Combine::sum;
  std::vector<std::size_t> shape;  ///< concatenate: shape[0] = number of realizations
  std::vector<double> data;        ///< row-major
  std::string unit = "1";
  std::size_t rows() const { return shape.empty() ? 1 : shape[0]; }
  /// Elements per row (per-realization arrays) or in total (sum arrays).
  std::size_t row_size() const;
};

/// Arrays keyed by their path below /ensemble ("temperature/sum", "realizations/seed").
class EnsembleData {
 public:
  /// Adds `values` (shape `shape`) to the sum array `path`, creating it (zeros) if missing.
  /// Throws std::invalid_argument if it exists with another shape or combine rule.
  void add_sum(const std::string& path, std::span<const double> values,
               std::vector<std::size_t> shape, const std::string& unit);
  void add_sum(const std::string& path, std::span<const double> values, const std::string& unit) {
    add_sum(path, values, {values.size()}, unit);
  }
  /// Appends one realization's row (row shape `row_shape`) to the per-realization array `path`.
  void append_row(const std::string& path, std::span<const double> row,
                  std::vector<std::size_t> row_shape, const std::string& unit);
  void append_row(const std::string& path, std::span<const double> row, const std::string& unit) {
    append_row(path, row, {row.size()}, unit);
  }
  /// Combines `other` into this (sums added, rows appended after this one's). Throws
  /// std::invalid_argument naming the first array whose path, shape or rule differ.
  void combine(const EnsembleData& other);

  bool has(const std::string& path) const { return arrays_.count(path) != 0; }
  /// Throws std::out_of_range naming the path when missing.
  const EnsembleArray& at(const std::string& path) const;
  const std::map<std::string, EnsembleArray>& arrays() const { return arrays_; }
  bool empty() const { return arrays_.empty(); }

  /// The arrays as bytes and back (MPI messages between ranks, docs/cluster.md): exact, so
  /// unpack(pack()) combines bit for bit as the original. unpack throws std::invalid_argument
  /// on bytes that pack did not write.
  std::vector<char> pack() const;
  static EnsembleData unpack(std::span<const char> bytes);

  /// Writes every array to /ensemble/<path> with attributes combine and unit.
  void write(io::H5mdWriter& writer) const;
  /// Reads every dataset under /ensemble that carries a combine attribute (files written
  /// before this record existed hold only {sum, sum_squares} of the time series: those are
  /// read as sum arrays).
  static EnsembleData read(const io::H5mdReader& reader);

 private:
  std::map<std::string, EnsembleArray> arrays_;
};

}  // namespace shaker::ensemble
