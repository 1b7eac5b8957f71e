#include "core/observe/collision_observer.hpp"

#include <cmath>

#include "core/io/h5md_writer.hpp"

namespace shaker::observe {

CollisionObserver::CollisionObserver(const Scene& scene)
    : scene_(scene), pairs_(blocks, 0.0), distance_(blocks, 0.0) {}

std::vector<double> CollisionObserver::tally_times() const {
  std::vector<double> t;
  for (std::size_t b = 1; b <= blocks; ++b)
    t.push_back(scene_.protocol.time * static_cast<double>(b) / blocks);
  return t;
}

void CollisionObserver::on_tally(double t_begin, double t_end, const Tally& tally) {
  const double mid = 0.5 * (t_begin + t_end);
  const auto b = std::min<std::size_t>(
      blocks - 1, static_cast<std::size_t>(std::floor(mid / scene_.protocol.time * blocks)));
  pairs_[b] += static_cast<double>(tally.pair);
  distance_[b] += tally.contact_distance;
}

bool CollisionObserver::save_progress(io::ByteSink& out) const {
  out.put_vector(pairs_);
  out.put_vector(distance_);
  return true;
}

void CollisionObserver::restore_progress(io::ByteSource& in) {
  in.get_vector(pairs_);
  in.get_vector(distance_);
}

void CollisionObserver::save(ensemble::EnsembleData& out) const {
  std::vector<double> row;
  const double dt = scene_.protocol.time / blocks;
  for (std::size_t b = 0; b < blocks; ++b) {
    row.push_back(pairs_[b]);
    row.push_back(distance_[b]);
    row.push_back(dt);
  }
  out.append_row("collisions/blocks", row, {blocks, 3}, "1, sigma, tau0");
}

CollisionObserver::Result CollisionObserver::evaluate(const std::vector<double>& rows,
                                                      std::size_t n_particles) {
  Result r;
  const double n = static_cast<double>(n_particles);
  double pairs = 0, dist = 0, time = 0;
  std::vector<double> rate, s;
  for (std::size_t i = 0; i + 2 < rows.size(); i += 3) {
    pairs += rows[i];
    dist += rows[i + 1];
    time += rows[i + 2];
    rate.push_back(2.0 * rows[i] / (n * rows[i + 2]));
    if (rows[i] > 0) s.push_back(rows[i + 1] / rows[i]);
  }
  r.rate = time > 0 ? 2.0 * pairs / (n * time) : 0.0;
  r.contact_distance = pairs > 0 ? dist / pairs : 0.0;
  r.rate_error = sample_mean(rate).error;
  r.contact_distance_error = sample_mean(s).error;
  return r;
}

void CollisionObserver::write(const ensemble::EnsembleData& data, int, io::H5mdWriter& w,
                              nlohmann::json& summary) const {
  const Result r = evaluate(data.at("collisions/blocks").data, scene_.N);
  w.write_array("/results/collisions/rate", std::vector<double>{r.rate}, {}, "1 / tau0");
  w.write_array("/results/collisions/rate_error", std::vector<double>{r.rate_error}, {},
                "1 / tau0");
  w.write_array("/results/collisions/contact_distance", std::vector<double>{r.contact_distance},
                {}, "sigma");
  w.write_array("/results/collisions/contact_distance_error",
                std::vector<double>{r.contact_distance_error}, {}, "sigma");
  w.set_attribute("/results/collisions/rate", "definition",
                  "r_c = 2 n_pair / (N t): sphere-sphere collisions per sphere per tau0");
  w.set_attribute("/results/collisions/contact_distance", "definition",
                  "s = mean |r_ij| projected on xy at pair collisions");
  summary["collision_rate_error"] = json_number(r.rate_error);
  summary["contact_distance_error"] = json_number(r.contact_distance_error);
}

}  // namespace shaker::observe
