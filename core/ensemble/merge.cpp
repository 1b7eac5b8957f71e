#include "core/ensemble/merge.hpp"

#include <glob.h>

#include <algorithm>
#include <filesystem>
#include <limits>
#include <map>
#include <set>

#include "core/ensemble/ensemble_data.hpp"
#include "core/io/h5md_reader.hpp"
#include "core/io/h5md_writer.hpp"
#include "core/observe/observer.hpp"
#include "core/scene/scene_toml.hpp"

namespace shaker::ensemble {

bool merge_may_differ(const std::string& key) {
  return key == "run.seed" || key == "run.name" || key == "run.output" || key == "run.threads" ||
         key == "protocol.realizations";
}

void check_mergeable(const Scene& a, const Scene& b, const std::string& name_a,
                     const std::string& name_b) {
  const auto fa = scene_flatten(a), fb = scene_flatten(b);
  std::map<std::string, std::string> mb(fb.begin(), fb.end());
  std::map<std::string, std::string> ma(fa.begin(), fa.end());
  for (const auto& [key, value] : fa) {
    if (merge_may_differ(key)) continue;
    auto it = mb.find(key);
    const std::string other = it == mb.end() ? "(absent)" : it->second;
    if (other != value)
      throw MergeError("cannot merge '" + name_b + "' with '" + name_a + "': scene field '" + key +
                       "' differs (" + value + " in '" + name_a + "', " + other + " in '" + name_b +
                       "'); only runs of the same scene form one ensemble");
  }
  for (const auto& [key, value] : fb)
    if (!merge_may_differ(key) && !ma.count(key))
      throw MergeError("cannot merge '" + name_b + "' with '" + name_a + "': scene field '" + key +
                       "' = " + value + " is set only in '" + name_b + "'");
}

namespace {

/// (seed, first stream) of a run file, for ordering; files without them sort last (merge_runs
/// then says what is wrong with them).
std::pair<double, double> first_realization_of(const std::string& path) {
  try {
    io::H5mdReader r(path);
    if (r.exists("/ensemble/realizations/seed") && r.exists("/ensemble/realizations/stream")) {
      const auto seed = r.read_doubles("/ensemble/realizations/seed");
      const auto stream = r.read_doubles("/ensemble/realizations/stream");
      if (!seed.empty() && !stream.empty()) return {seed.front(), stream.front()};
    }
  } catch (const std::exception&) {
  }
  return {std::numeric_limits<double>::infinity(), 0.0};
}

}  // namespace

std::vector<std::string> expand_merge_inputs(const std::vector<std::string>& arguments,
                                             const std::string& output) {
  namespace fs = std::filesystem;
  std::vector<std::string> out;
  auto is_output = [&](const fs::path& p) {
    std::error_code ec;
    return fs::exists(output, ec) && fs::equivalent(p, output, ec);
  };
  auto add_sorted = [&](std::vector<std::string> found) {
    std::vector<std::pair<std::pair<double, double>, std::string>> keyed;
    for (auto& f : found) keyed.emplace_back(first_realization_of(f), std::move(f));
    std::stable_sort(keyed.begin(), keyed.end(),
                     [](const auto& a, const auto& b) { return a.first < b.first; });
    for (auto& [key, f] : keyed) out.push_back(std::move(f));
  };
  for (const std::string& arg : arguments) {
    std::error_code ec;
    if (fs::is_directory(arg, ec)) {
      std::vector<std::string> found;
      for (const auto& e : fs::directory_iterator(arg, ec))
        if (e.is_regular_file(ec) && e.path().extension() == ".h5" && !is_output(e.path()))
          found.push_back(e.path().string());
      std::sort(found.begin(), found.end());
      if (found.empty())
        throw MergeError("shaker merge: directory '" + arg + "' holds no .h5 file to merge");
      add_sorted(std::move(found));
    } else if (arg.find_first_of("*?[") != std::string::npos && !fs::exists(arg, ec)) {
      glob_t g{};
      const int rc = ::glob(arg.c_str(), 0, nullptr, &g);
      std::vector<std::string> found;
      if (rc == 0)
        for (std::size_t i = 0; i < g.gl_pathc; ++i) {
          const std::string f = g.gl_pathv[i];
          if (f.size() >= 4 && f.compare(f.size() - 4, 4, ".tmp") == 0) continue;
          if (fs::is_regular_file(f, ec) && !is_output(f)) found.push_back(f);
        }
      globfree(&g);
      if (found.empty()) throw MergeError("shaker merge: no file matches '" + arg + "'");
      add_sorted(std::move(found));
    } else {
      if (!fs::exists(arg, ec)) throw MergeError("shaker merge: input '" + arg + "' does not exist");
      out.push_back(arg);
    }
  }
  return out;
}

nlohmann::json merge_runs(const std::vector<std::string>& inputs, const std::string& output,
                          bool overwrite) {
  if (inputs.size() < 2)
    throw MergeError("shaker merge needs at least two input files (got " +
                     std::to_string(inputs.size()) + ")");
  namespace fs = std::filesystem;
  for (const auto& in : inputs) {
    std::error_code ec;
    if (fs::exists(output, ec) && fs::exists(in, ec) && fs::equivalent(in, output, ec))
      throw MergeError("the merge output '" + output + "' is one of its inputs");
  }
  std::vector<Scene> scenes;
  EnsembleData data;
  std::map<std::pair<double, double>, std::string> seen;  // (seed, stream) -> file
  nlohmann::json first_summary;
  bool all_passed = true;
  for (const auto& path : inputs) {
    io::H5mdReader r(path);
    if (!r.exists("/parameters/scene_toml"))
      throw MergeError("'" + path + "' is not a shaker output (no /parameters/scene_toml)");
    scenes.push_back(parse_scene(r.read_string("/parameters/scene_toml"), path + ":/parameters"));
    if (scenes.size() > 1) check_mergeable(scenes.front(), scenes.back(), inputs.front(), path);
    EnsembleData d = EnsembleData::read(r);
    if (!d.has("realizations/stream") || !d.has("realizations/seed"))
      throw MergeError("'" + path +
                       "' has no ensemble record (/ensemble/realizations): it was "
                       "written by an older shaker; rerun it to merge it");
    const auto& seeds = d.at("realizations/seed").data;
    const auto& streams = d.at("realizations/stream").data;
    for (std::size_t k = 0; k < streams.size(); ++k) {
      const auto key = std::make_pair(seeds[k], streams[k]);
      auto [it, fresh] = seen.emplace(key, path);
      if (!fresh)
        throw MergeError("realization (seed " + std::to_string(static_cast<long long>(seeds[k])) +
                         ", stream " + std::to_string(static_cast<long long>(streams[k])) +
                         ") is in both '" + it->second + "' and '" + path +
                         "': the same realization twice is not an ensemble; run the second with "
                         "another run.seed (--seed) or another first realization");
    }
    try {
      data.combine(d);
    } catch (const std::invalid_argument& e) {
      throw MergeError("cannot merge '" + path + "': " + e.what());
    }
    if (r.has_attribute("/", "validator") && r.read_string_attribute("/", "validator") != "passed")
      all_passed = false;
    if (first_summary.is_null() && r.has_attribute("/", "summary_json"))
      first_summary = nlohmann::json::parse(r.read_string_attribute("/", "summary_json"));
  }

  Scene merged = scenes.front();
  merged.protocol.realizations = observe::realizations_in(data);
  merged.output = output;
  io::H5mdWriter w(output, overwrite, "shaker", "0.1.0");
  w.write_parameters(scene_to_toml(merged), scene_parameters(merged));
  w.copy_object(inputs.front(), "/particles");
  nlohmann::json j = observe::write_ensemble_results(merged, data, w);
  if (first_summary.is_object())
    for (const auto& [key, value] : first_summary.items())
      if (!j.contains(key)) j[key] = value;  // engine figures (threads, memory, ...) of the first
  j["output"] = output;
  j["merged_from"] = inputs;
  j.erase("first_realization");
  w.set_attribute("/", "summary_json", j.dump());
  w.set_attribute("/", "validator", all_passed ? "passed" : "FAILED in at least one input");
  std::string from;
  for (const auto& in : inputs) from += (from.empty() ? "" : ", ") + in;
  w.set_attribute("/", "merged_from", from);
  w.finalize();
  return j;
}

}  // namespace shaker::ensemble
