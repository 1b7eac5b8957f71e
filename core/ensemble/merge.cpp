#include "core/ensemble/merge.hpp"

#include <filesystem>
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

nlohmann::json merge_runs(const std::vector<std::string>& inputs, const std::string& output,
                          bool overwrite) {
  if (inputs.size() < 2) throw MergeError("shaker merge needs at least two input files");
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
