#pragma once
/// \file
/// `shaker merge A.h5 B.h5 ... -o C.h5`: combines runs of one scene into one ensemble, exactly:
/// C holds what one run over all their realizations would hold (same means, errors and fits,
/// up to the rounding order of the sums), because every result is recomputed from the
/// combined /ensemble record (core/ensemble/ensemble_data.hpp).
///
/// Realizations are identified by (run.seed, stream): realization k of a run with
/// --first-realization f (RunOptions::first_realization) is stream f + k of its seed, and
/// /ensemble/realizations/{seed, stream} lists them in order. Inputs must be the same scene
/// (every field but run.seed, run.name, run.output, run.threads and protocol.realizations),
/// hold the ensemble record, and not share a realization; otherwise MergeError names the
/// field or the realization. The merged /parameters are the first input's scene with
/// protocol.realizations = the total (its run.seed is the first input's; with several seeds
/// the realizations actually held are those listed in /ensemble/realizations). Snapshots
/// (/particles) are copied from the first input.

#include <nlohmann/json.hpp>
#include <stdexcept>
#include <string>
#include <vector>

#include "core/scene/scene.hpp"

namespace shaker::ensemble {

class MergeError : public std::runtime_error {
 public:
  using std::runtime_error::runtime_error;
};

/// Scene fields that may differ between merged runs.
bool merge_may_differ(const std::string& flat_key);

/// Throws MergeError naming the first scene field (other than those merge_may_differ allows)
/// in which `a` and `b` differ; `name_a`, `name_b` name the files in the message.
void check_mergeable(const Scene& a, const Scene& b, const std::string& name_a,
                     const std::string& name_b);

/// The input files of `shaker merge` from its arguments: a file as it is; a directory, its
/// *.h5 files; a glob pattern (with * ? or [...], as a job array's `parts/part-*.h5`, quoted
/// against the shell or not), the files it matches. The files a directory or pattern gives
/// are ordered by (run.seed, first stream) read from each, so parts 1, 2, ..., 10 merge in
/// stream order whatever their names; `output` and unfinished `.tmp` files are left out.
/// Throws MergeError naming an argument that is neither a file nor matches any.
std::vector<std::string> expand_merge_inputs(const std::vector<std::string>& arguments,
                                             const std::string& output);

/// Merges `inputs` (at least 2) into `output`; returns the summary JSON of the merged ensemble
/// (also stored as the root attribute summary_json). Refuses an existing output unless
/// `overwrite`; an output equal to an input is refused.
nlohmann::json merge_runs(const std::vector<std::string>& inputs, const std::string& output,
                          bool overwrite);

}  // namespace shaker::ensemble
