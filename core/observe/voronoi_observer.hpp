#pragma once
/// \file
/// Voronoi local density rho_i = 1 / A_i of every sphere (A_i the area of its periodic 2-D
/// Voronoi cell of the projected positions, voro++; slit cells clipped by the walls) at every
/// stored frame's time (stored_frames: protocol.snapshots and the final time; docs/model.md
/// "Measurements"). Realization 0 stores it with its frames as /particles/all/voronoi_density
/// (H5MD per-particle scalar); every realization adds to the ensemble distribution of local
/// density at each frame time:
/// /results/voronoi_density/{time, density [bins] (bin centres), pdf [times][bins],
/// mean (also as value), variance [times]}, bins of width 0.01 sigma^-2 on [0, 1.2) (beyond: last bin).

#include "core/observe/observer.hpp"

namespace shaker::observe {

class VoronoiObserver final : public Observer {
 public:
  static constexpr std::size_t bins = 120;
  static constexpr double bin_width = 0.01;
  explicit VoronoiObserver(const Scene& scene);
  std::string name() const override { return "voronoi"; }
  std::vector<double> snapshot_times() const override { return stored_frames(scene_); }
  void on_snapshot(const ParticleSnapshot& snap) override;
  std::vector<std::pair<std::string, std::pair<std::string, std::vector<double>>>> particle_fields(
      const ParticleSnapshot& snap) override;
  void save(ensemble::EnsembleData& out) const override;
  bool save_progress(io::ByteSink& out) const override;
  void restore_progress(io::ByteSource& in) override;
  void write(const ensemble::EnsembleData& data, int realizations, io::H5mdWriter& writer,
             nlohmann::json& summary) const override;

  /// Local density of every sphere of `snap` (sigma^-2), in particle order.
  static std::vector<double> local_density(const Scene& scene, const ParticleSnapshot& snap);

 private:
  const Scene& scene_;
  std::size_t next_ = 0;
  std::vector<double> hist_, sum_, sum2_;
  std::vector<double> last_;  // densities of the latest snapshot
  double last_time_ = -1.0;
};

}  // namespace shaker::observe
