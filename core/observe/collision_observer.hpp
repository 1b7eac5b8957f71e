#pragma once
/// \file
/// Sphere-sphere collision rate per particle and mean projected contact distance
/// (docs/model.md "Measurements"), from the engine's tallies over the production window:
///   r_c = 2 n_pair / (N t),        s = (1/n_pair) sum_PP |r_ij|_xy,
/// (every pair collision involves two spheres; |r_ij|_xy < sigma is the distance of the centres
/// projected on the xy plane). Errors: production is cut into `blocks` equal time blocks per
/// realization; all K x blocks block values are treated as independent samples (blocks much
/// longer than the collision time), r_c error = sd(r_c,b)/sqrt(K blocks), and the same for s.
/// Writes /results/collisions/{rate, rate_error, contact_distance, contact_distance_error}
/// (scalars) and adds collision_rate_error, contact_distance_error to the summary.

#include "core/observe/observer.hpp"

namespace shaker::observe {

class CollisionObserver final : public Observer {
 public:
  static constexpr std::size_t blocks = 16;
  explicit CollisionObserver(const Scene& scene);
  std::string name() const override { return "collisions"; }
  std::vector<double> tally_times() const override;
  void on_tally(double t_begin, double t_end, const Tally& tally) override;
  void save(ensemble::EnsembleData& out) const override;
  bool save_progress(io::ByteSink& out) const override;
  void restore_progress(io::ByteSource& in) override;
  void write(const ensemble::EnsembleData& data, int realizations, io::H5mdWriter& writer,
             nlohmann::json& summary) const override;

  struct Result {
    double rate = 0.0, rate_error = 0.0;
    double contact_distance = 0.0, contact_distance_error = 0.0;
  };
  /// r_c and s from the per-realization block rows (pairs, distance sum, duration).
  static Result evaluate(const std::vector<double>& rows, std::size_t n_particles);

 private:
  const Scene& scene_;
  std::vector<double> pairs_, distance_;
};

}  // namespace shaker::observe
