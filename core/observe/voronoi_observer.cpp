#include "core/observe/voronoi_observer.hpp"

#include <algorithm>
#include <cmath>

#include "core/analysis/voronoi_density.hpp"
#include "core/io/h5md_writer.hpp"

namespace shaker::observe {

VoronoiObserver::VoronoiObserver(const Scene& scene) : scene_(scene) {
  const std::size_t n = stored_frames(scene).size();
  hist_.assign(n * bins, 0.0);
  sum_.assign(n, 0.0);
  sum2_.assign(n, 0.0);
}

std::vector<double> VoronoiObserver::local_density(const Scene& scene,
                                                   const ParticleSnapshot& snap) {
  analysis::VoronoiOptions o;
  o.lx = scene.Lx;
  o.ly = scene.Ly;
  o.periodic_x = scene.periodic_x();
  if (o.periodic_x) return analysis::voronoi_density(snap.x, snap.y, o);
  std::vector<double> x(snap.x);  // a sphere touching a wall may sit 1e-15 beyond it
  for (double& v : x) v = std::clamp(v, 0.0, scene.Lx);
  return analysis::voronoi_density(x, snap.y, o);
}

void VoronoiObserver::on_snapshot(const ParticleSnapshot& snap) {
  if (next_ >= sum_.size()) return;
  last_ = local_density(scene_, snap);
  last_time_ = snap.time;
  for (double d : last_) {
    const auto b =
        std::min<std::size_t>(bins - 1, static_cast<std::size_t>(std::max(0.0, d / bin_width)));
    hist_[next_ * bins + b] += 1.0;
    sum_[next_] += d;
    sum2_[next_] += d * d;
  }
  ++next_;
}

std::vector<std::pair<std::string, std::pair<std::string, std::vector<double>>>>
VoronoiObserver::particle_fields(const ParticleSnapshot& snap) {
  if (snap.time != last_time_) {
    last_ = local_density(scene_, snap);
    last_time_ = snap.time;
  }
  return {{"voronoi_density", {"1 / sigma^2", last_}}};
}

bool VoronoiObserver::save_progress(io::ByteSink& out) const {
  out.put<std::uint64_t>(next_);
  out.put_vector(hist_);
  out.put_vector(sum_);
  out.put_vector(sum2_);
  // The latest densities are recomputed from the next snapshot (the cache only saves work).
  return true;
}

void VoronoiObserver::restore_progress(io::ByteSource& in) {
  next_ = in.get<std::uint64_t>();
  in.get_vector(hist_);
  in.get_vector(sum_);
  in.get_vector(sum2_);
}

void VoronoiObserver::save(ensemble::EnsembleData& out) const {
  const std::size_t n = sum_.size();
  out.add_sum("voronoi_density/histogram", hist_, {n, bins}, "1");
  out.add_sum("voronoi_density/sum", sum_, {n}, "1 / sigma^2");
  out.add_sum("voronoi_density/sum_squares", sum2_, {n}, "1 / sigma^4");
}

void VoronoiObserver::write(const ensemble::EnsembleData& data, int, io::H5mdWriter& w,
                            nlohmann::json&) const {
  const auto& hist = data.at("voronoi_density/histogram").data;
  const auto& sum = data.at("voronoi_density/sum").data;
  const auto& sum2 = data.at("voronoi_density/sum_squares").data;
  const std::size_t n = sum.size();
  std::vector<double> centre(bins), pdf(n * bins), mean(n), var(n);
  for (std::size_t b = 0; b < bins; ++b) centre[b] = (b + 0.5) * bin_width;
  for (std::size_t i = 0; i < n; ++i) {
    double total = 0;
    for (std::size_t b = 0; b < bins; ++b) total += hist[i * bins + b];
    for (std::size_t b = 0; b < bins; ++b)
      pdf[i * bins + b] = total > 0 ? hist[i * bins + b] / (total * bin_width) : 0.0;
    mean[i] = total > 0 ? sum[i] / total : 0.0;
    var[i] = total > 0 ? std::max(0.0, sum2[i] / total - mean[i] * mean[i]) : 0.0;
  }
  const std::string g = "/results/voronoi_density/";
  const std::vector<double> times = stored_frames(scene_);
  w.write_array(g + "time", times, {n}, "tau0");
  w.write_array(g + "value", mean, {n}, "1 / sigma^2");
  w.set_attribute(g + "value", "definition", "mean local density at each time (= mean)");
  w.write_array(g + "density", centre, {bins}, "1 / sigma^2");
  w.write_array(g + "pdf", pdf, {n, bins}, "sigma^2");
  w.write_array(g + "mean", mean, {n}, "1 / sigma^2");
  w.write_array(g + "variance", var, {n}, "1 / sigma^4");
}

}  // namespace shaker::observe
