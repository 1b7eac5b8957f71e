#include "core/observe/pair_correlation_observer.hpp"

#include <algorithm>
#include <cmath>

#include "core/io/h5md_writer.hpp"

namespace shaker::observe {

analysis::PairCorrelationOptions PairCorrelationObserver::options(const Scene& scene) {
  analysis::PairCorrelationOptions o;
  o.lx = scene.Lx;
  o.ly = scene.Ly;
  o.periodic_x = scene.periodic_x();
  o.dr = scene.observers.correlation_dr;
  o.r_max = scene.periodic_x() ? 0.0 : 0.5 * scene.Ly;
  // Grid counts beyond r_cut = 10 sigma on cells of side a = 0.25 sigma (the estimator's own
  // choice for dr >= 0.5): at L = 400 the FFT grid is 1600^2 instead of 4000^2 (two
  // transforms 20 ms instead of 400 ms, 20 MB instead of 128 MB). The cell-pair window then
  // smooths h(r >= 10 sigma) over sd a/sqrt(6) = 0.1 sigma per axis, a bias of about
  // (a^2/12) laplacian(h) ~ 0.005 h / l^2 for a tail varying on a length l (2e-4 h at
  // l = 5 sigma), far below the statistical errors there; uniform points still give E[h] = 0
  // exactly (PairCorrelation.ObserverGridRecoversAnalyticCorrelation). Only above exact_limit.
  o.grid_spacing = 0.25;
  return o;
}

std::vector<double> PairCorrelationObserver::window(const Scene& scene, std::size_t i) {
  const double t = scene.observers.correlation_times.at(i);
  const double width = scene.observers.correlation_window, end = scene.protocol.time;
  const int n = scene.observers.correlation_samples;
  if (n <= 1 || width <= 0) return {t};
  double lo = t - 0.5 * width;
  lo = std::clamp(lo, 0.0, std::max(0.0, end - width));
  std::vector<double> out;
  for (int j = 0; j < n; ++j) out.push_back(std::min(end, lo + width * (j + 0.5) / n));
  return out;
}

PairCorrelationObserver::PairCorrelationObserver(const Scene& scene)
    : scene_(scene), options_(options(scene)) {
  const std::size_t nt = scene.observers.correlation_times.size();
  for (std::size_t i = 0; i < nt; ++i)
    for (double t : window(scene, i)) samples_.emplace_back(t, i);
  std::stable_sort(samples_.begin(), samples_.end(),
                   [](const auto& a, const auto& b) { return a.first < b.first; });
  hist_.assign(nt, analysis::make_pair_histogram(options_));
}

std::vector<double> PairCorrelationObserver::snapshot_times() const {
  std::vector<double> t;
  for (const auto& s : samples_) t.push_back(s.first);
  return t;
}

void PairCorrelationObserver::on_snapshot(const ParticleSnapshot& snap) {
  if (next_ >= samples_.size()) return;
  analysis::PairHistogram& h = hist_[samples_[next_++].second];
  // One counter for all snapshots of the realization: its tables, cell list, grid and FFTW
  // plans are made at the first snapshot (not when the observer is made for write()).
  if (!counter_) counter_ = std::make_unique<analysis::PairCounter>(options_);
  if (scene_.N <= exact_limit) {
    counter_->accumulate_cells(snap.x, snap.y, h);
  } else {
    counter_->accumulate(snap.x, snap.y, h);
  }
}

void PairCorrelationObserver::save(ensemble::EnsembleData& out) const {
  const std::size_t nt = hist_.size(), nb = hist_.empty() ? 0 : hist_[0].pairs.size();
  std::vector<double> pairs, ideal, var, h, h2, snaps;
  for (const auto& hi : hist_) {
    pairs.insert(pairs.end(), hi.pairs.begin(), hi.pairs.end());
    ideal.insert(ideal.end(), hi.ideal.begin(), hi.ideal.end());
    var.insert(var.end(), hi.variance.begin(), hi.variance.end());
    snaps.push_back(static_cast<double>(hi.snapshots));
    for (std::size_t b = 0; b < nb; ++b) {
      const double v = hi.ideal[b] > 0 ? hi.pairs[b] / hi.ideal[b] - 1.0 : 0.0;
      h.push_back(v);
      h2.push_back(v * v);
    }
  }
  out.add_sum("pair_correlation/pairs", pairs, {nt, nb}, "1");
  out.add_sum("pair_correlation/ideal", ideal, {nt, nb}, "1");
  out.add_sum("pair_correlation/variance", var, {nt, nb}, "1");
  out.add_sum("pair_correlation/snapshots", snaps, {nt}, "1");
  out.add_sum("pair_correlation/h_sum", h, {nt, nb}, "1");
  out.add_sum("pair_correlation/h_sum_squares", h2, {nt, nb}, "1");
}

void PairCorrelationObserver::write(const ensemble::EnsembleData& data, int K, io::H5mdWriter& w,
                                    nlohmann::json&) const {
  const auto& pairs = data.at("pair_correlation/pairs");
  const std::size_t nt = pairs.shape.at(0), nb = pairs.shape.at(1);
  const auto& ideal = data.at("pair_correlation/ideal").data;
  const auto& var = data.at("pair_correlation/variance").data;
  const auto& snaps = data.at("pair_correlation/snapshots").data;
  const auto& hs = data.at("pair_correlation/h_sum").data;
  const auto& hs2 = data.at("pair_correlation/h_sum_squares").data;
  const bool scatter = K >= 4;
  std::vector<double> r, time, value, error, error_binomial, offset, offset_error;
  for (std::size_t i = 0; i < nt; ++i) {
    analysis::PairHistogram h = analysis::make_pair_histogram(options_);
    h.pairs.assign(pairs.data.begin() + i * nb, pairs.data.begin() + (i + 1) * nb);
    h.ideal.assign(ideal.begin() + i * nb, ideal.begin() + (i + 1) * nb);
    h.variance.assign(var.begin() + i * nb, var.begin() + (i + 1) * nb);
    h.snapshots = static_cast<std::size_t>(snaps[i]);
    const analysis::PairCorrelation g = analysis::normalise_pairs(h, options_);
    if (i == 0) r = g.r;
    const std::vector<double> win = window(scene_, i);
    double tm = 0;
    for (double t : win) tm += t / win.size();
    time.push_back(tm);
    for (std::size_t b = 0; b < nb; ++b) {
      value.push_back(g.h[b]);
      error_binomial.push_back(g.h_error[b]);
      if (scatter) {
        const double m = hs[i * nb + b] / K;
        // Standard error of the mean of K samples: sqrt((<h^2> - <h>^2) / (K - 1)).
        const double v = std::max(0.0, (hs2[i * nb + b] / K - m * m) / (K - 1));
        error.push_back(std::sqrt(v));
      } else {
        error.push_back(g.h_error[b]);
      }
    }
    offset.push_back(g.offset);
    offset_error.push_back(g.offset_error);
  }
  const std::string g = "/observables/pair_correlation/";
  w.write_array(g + "r", r, {nb}, "sigma");
  w.write_array(g + "time", time, {nt}, "tau0");
  w.write_array(g + "value", value, {nt, nb}, "1");
  w.write_array(g + "error", error, {nt, nb}, "1");
  w.write_array(g + "error_binomial", error_binomial, {nt, nb}, "1");
  w.write_array(g + "offset", offset, {nt}, "1");
  w.write_array(g + "offset_error", offset_error, {nt}, "1");
  w.write_array(g + "snapshots", snaps, {nt}, "1");
  w.set_attribute(
      g + "value", "definition",
      "h(r) = g(r) - 1 of the projected positions, pooled over snapshots and realizations");
  w.set_attribute(g + "error", "method",
                  scatter ? "standard error of the mean over realizations"
                          : "binomial pair-count error (fewer than 4 realizations)");
  w.set_attribute(g + "value", "estimator",
                  scene_.N <= exact_limit
                      ? "exact cell-list pair counts"
                      : "exact pairs below r_cut = 10 sigma, FFT grid counts (cells of side "
                        "<= 0.25 sigma) above");
}

}  // namespace shaker::observe
