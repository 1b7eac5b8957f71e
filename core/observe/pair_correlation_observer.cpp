#include "core/observe/pair_correlation_observer.hpp"

#include <algorithm>
#include <stdexcept>
#include <cmath>
#include <map>

#include "core/io/h5md_writer.hpp"

namespace shaker::observe {

namespace {

/// h = n / E - 1 of one histogram's bins (0 where E = 0: no pair can be there).
std::vector<double> ratio_minus_one(const std::vector<double>& n, const std::vector<double>& e) {
  std::vector<double> h(n.size());
  for (std::size_t b = 0; b < n.size(); ++b) h[b] = e[b] > 0 ? n[b] / e[b] - 1.0 : 0.0;
  return h;
}

/// Standard error of the mean of K samples from their sum and sum of squares.
double scatter_error(double sum, double sum2, int K) {
  if (K < 2) return 0.0;
  const double m = sum / K;
  return std::sqrt(std::max(0.0, (sum2 / K - m * m) / (K - 1)));
}

std::vector<double> slice(const std::vector<double>& v, std::size_t i, std::size_t n) {
  return {v.begin() + static_cast<std::ptrdiff_t>(i * n),
          v.begin() + static_cast<std::ptrdiff_t>((i + 1) * n)};
}

/// Lag-1 correlation, over consecutive branches of the same chain, of each column of the
/// per-realization summary: branched realizations are independent when these are consistent
/// with 0 (error 1/sqrt(pairs)); a branch interval shorter than the steady state's
/// correlation time shows as a positive correlation.
void write_branch_independence(const ensemble::EnsembleData& data, io::H5mdWriter& w,
                               nlohmann::json& summary) {
  if (!data.has("realizations/branch") || !data.has("pair_correlation/wide/realization_summary"))
    return;
  const auto& br = data.at("realizations/branch").data;  // [K][3]: chain, branch, time
  const auto& sm = data.at("pair_correlation/wide/realization_summary").data;  // [K][2]
  const std::size_t K = br.size() / 3;
  if (sm.size() != 2 * K) return;
  std::map<std::pair<long, long>, std::size_t> at;
  for (std::size_t k = 0; k < K; ++k)
    if (br[3 * k] >= 0) at[{std::lround(br[3 * k]), std::lround(br[3 * k + 1])}] = k;
  if (at.empty()) return;
  std::vector<double> corr, err;
  std::size_t pairs = 0;
  for (int col = 0; col < 2; ++col) {
    std::vector<double> a, b;
    for (const auto& [key, k] : at) {
      const auto next = at.find({key.first, key.second + 1});
      if (next == at.end()) continue;
      a.push_back(sm[2 * k + col]);
      b.push_back(sm[2 * next->second + col]);
    }
    pairs = a.size();
    if (a.size() < 3) return;
    double ma = 0, mb = 0;
    for (std::size_t i = 0; i < a.size(); ++i) {
      ma += a[i] / a.size();
      mb += b[i] / b.size();
    }
    double sab = 0, saa = 0, sbb = 0;
    for (std::size_t i = 0; i < a.size(); ++i) {
      sab += (a[i] - ma) * (b[i] - mb);
      saa += (a[i] - ma) * (a[i] - ma);
      sbb += (b[i] - mb) * (b[i] - mb);
    }
    corr.push_back(saa > 0 && sbb > 0 ? sab / std::sqrt(saa * sbb) : 0.0);
    err.push_back(1.0 / std::sqrt(double(a.size())));
  }
  const std::string g = "/results/pair_correlation/branch_independence/";
  w.write_array(g + "lag1_correlation", corr, {2}, "1");
  w.write_array(g + "error", err, {2}, "1");
  w.set_attribute(g + "lag1_correlation", "columns",
                  "baseline h over [5, 15] sigma; last time's Delta h over [r_max/2, r_max]");
  const bool independent = std::abs(corr[0]) < 3 * err[0] && std::abs(corr[1]) < 3 * err[1];
  summary["branch_independence"] = {{"lag1_correlation", corr},
                                    {"error", err},
                                    {"pairs", pairs},
                                    {"consistent_with_independent", independent}};
}

}  // namespace

analysis::PairCorrelationOptions PairCorrelationObserver::options(const Scene& scene) {
  analysis::PairCorrelationOptions o;
  // In the slit, centres live in [sigma/2, Lx - sigma/2]: the uniform reference of the
  // normalisation is that band of width Lx - sigma (x is shifted into [0, Lx - sigma]).
  o.lx = scene.periodic_x() ? scene.Lx : scene.Lx - scene.diameter;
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
  // Boxes beyond 800 sigma keep the grid at 3200^2 cells (a = L / 3200: 0.5 sigma at L = 1600,
  // a smoothing of sd 0.2 sigma, still far below the wide bins' 0.5 sigma at r = 10): a
  // snapshot of N = 1.28 million then takes 0.47 s instead of 1.4 s (bench_analysis,
  // BM_PairCounter/1280000).
  o.grid_spacing = std::max(0.25, std::max(scene.Lx, scene.Ly) / 3200.0);
  return o;
}

analysis::WideBins PairCorrelationObserver::wide_bins(const Scene& scene) {
  const analysis::PairHistogram h = analysis::make_pair_histogram(options(scene));
  return analysis::make_wide_bins(scene.observers.correlation_dr, h.pairs.size(),
                                  scene.observers.correlation_wide_from,
                                  scene.observers.correlation_relative_width);
}

PairCorrelationObserver::PairCorrelationObserver(const Scene& scene)
    : scene_(scene), options_(options(scene)), plan_(plan_correlation(scene)),
      wide_(wide_bins(scene)) {
  const std::size_t nt = plan_.times.size();
  for (std::size_t i = 0; i < nt; ++i)
    for (double t : plan_.samples[i]) samples_.emplace_back(t, i);
  for (double t : plan_.baseline) samples_.emplace_back(t, nt);
  std::stable_sort(samples_.begin(), samples_.end(),
                   [](const auto& a, const auto& b) { return a.first < b.first; });
  hist_.assign(nt + (plan_.baseline.empty() ? 0 : 1), analysis::make_pair_histogram(options_));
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
  std::span<const double> x = snap.x;
  if (!scene_.periodic_x()) {
    shifted_x_.resize(snap.x.size());
    const double lo = 0.5 * scene_.diameter;
    for (std::size_t i = 0; i < snap.x.size(); ++i)
      shifted_x_[i] = std::clamp(snap.x[i] - lo, 0.0, options_.lx);
    x = shifted_x_;
  }
  if (scene_.N <= exact_limit) {
    counter_->accumulate_cells(x, snap.y, h);
  } else {
    counter_->accumulate(x, snap.y, h);
  }
}

bool PairCorrelationObserver::save_progress(io::ByteSink& out) const {
  out.put<std::uint64_t>(next_);
  out.put<std::uint64_t>(hist_.size());
  for (const analysis::PairHistogram& h : hist_) {
    out.put(h.dr);
    out.put_vector(h.pairs);
    out.put_vector(h.ideal);
    out.put_vector(h.variance);
    out.put<std::uint64_t>(h.snapshots);
    out.put(h.grid_spacing_x);
    out.put(h.grid_spacing_y);
    out.put(h.r_cut);
  }
  return true;
}

void PairCorrelationObserver::restore_progress(io::ByteSource& in) {
  next_ = in.get<std::uint64_t>();
  if (in.get<std::uint64_t>() != hist_.size())
    throw std::runtime_error("checkpoint: h(r, t) times do not match the scene");
  for (analysis::PairHistogram& h : hist_) {
    h.dr = in.get<double>();
    in.get_vector(h.pairs);
    in.get_vector(h.ideal);
    in.get_vector(h.variance);
    h.snapshots = in.get<std::uint64_t>();
    h.grid_spacing_x = in.get<double>();
    h.grid_spacing_y = in.get<double>();
    h.r_cut = in.get<double>();
  }
}

void PairCorrelationObserver::save(ensemble::EnsembleData& out) const {
  const std::size_t nt = plan_.times.size(), nb = hist_.empty() ? 0 : hist_[0].pairs.size();
  const std::size_t nw = wide_.size();
  const bool baseline = !plan_.baseline.empty();
  auto fine = [&](const std::string& prefix, std::size_t lo, std::size_t hi) {
    std::vector<double> pairs, ideal, var, h, h2, snaps;
    for (std::size_t i = lo; i < hi; ++i) {
      const analysis::PairHistogram& hi_ = hist_[i];
      pairs.insert(pairs.end(), hi_.pairs.begin(), hi_.pairs.end());
      ideal.insert(ideal.end(), hi_.ideal.begin(), hi_.ideal.end());
      var.insert(var.end(), hi_.variance.begin(), hi_.variance.end());
      snaps.push_back(static_cast<double>(hi_.snapshots));
      for (double v : ratio_minus_one(hi_.pairs, hi_.ideal)) {
        h.push_back(v);
        h2.push_back(v * v);
      }
    }
    const std::size_t rows = hi - lo;
    out.add_sum(prefix + "pairs", pairs, {rows, nb}, "1");
    out.add_sum(prefix + "ideal", ideal, {rows, nb}, "1");
    out.add_sum(prefix + "variance", var, {rows, nb}, "1");
    out.add_sum(prefix + "snapshots", snaps, {rows}, "1");
    out.add_sum(prefix + "h_sum", h, {rows, nb}, "1");
    out.add_sum(prefix + "h_sum_squares", h2, {rows, nb}, "1");
  };
  fine("pair_correlation/", 0, nt);
  if (baseline) fine("pair_correlation/baseline/", nt, nt + 1);
  if (nw == 0) return;

  // This realization's h_k on the wide bins, its baseline and Delta_k with its outer product.
  auto wide_h = [&](const analysis::PairHistogram& h) {
    return ratio_minus_one(analysis::sum_into(wide_, h.pairs), analysis::sum_into(wide_, h.ideal));
  };
  std::vector<double> base(nw, 0.0);
  if (baseline) base = wide_h(hist_[nt]);
  std::vector<double> hs, hs2, ds, douter;
  for (std::size_t i = 0; i < nt; ++i) {
    const std::vector<double> h = wide_h(hist_[i]);
    for (double v : h) {
      hs.push_back(v);
      hs2.push_back(v * v);
    }
    if (!baseline) continue;
    std::vector<double> d(nw);
    for (std::size_t j = 0; j < nw; ++j) d[j] = h[j] - base[j];
    ds.insert(ds.end(), d.begin(), d.end());
    for (std::size_t a = 0; a < nw; ++a)
      for (std::size_t b = 0; b < nw; ++b) douter.push_back(d[a] * d[b]);
  }
  out.add_sum("pair_correlation/wide/h_sum", hs, {nt, nw}, "1");
  out.add_sum("pair_correlation/wide/h_sum_squares", hs2, {nt, nw}, "1");
  if (!baseline) return;
  std::vector<double> b2(nw);
  for (std::size_t j = 0; j < nw; ++j) b2[j] = base[j] * base[j];
  out.add_sum("pair_correlation/wide/baseline_sum", base, {nw}, "1");
  out.add_sum("pair_correlation/wide/baseline_sum_squares", b2, {nw}, "1");
  out.add_sum("pair_correlation/wide/delta_sum", ds, {nt, nw}, "1");
  out.add_sum("pair_correlation/wide/delta_outer", douter, {nt, nw, nw}, "1");
  // Two numbers per realization for the independence check of branched realizations
  // (write()): the baseline's mean over [5, 15] sigma and the last time's Delta h over the
  // outer half of the range.
  const double r_max = correlation_r_max(scene_);
  double b_sum = 0, b_n = 0, d_sum = 0, d_n = 0;
  for (std::size_t j = 0; j < nw; ++j) {
    const double r = 0.5 * (wide_.lower(j) + wide_.upper(j));
    if (r >= 5 && r <= 15) {
      b_sum += base[j];
      b_n += 1;
    }
    if (r >= 0.5 * r_max && nt > 0) {
      d_sum += ds[(nt - 1) * nw + j];
      d_n += 1;
    }
  }
  out.append_row("pair_correlation/wide/realization_summary",
                 std::vector<double>{b_n > 0 ? b_sum / b_n : 0.0, d_n > 0 ? d_sum / d_n : 0.0},
                 "1");
}

void PairCorrelationObserver::write(const ensemble::EnsembleData& data, int K, io::H5mdWriter& w,
                                    nlohmann::json& summary) const {
  const auto& pairs = data.at("pair_correlation/pairs");
  const std::size_t nt = pairs.shape.at(0), nb = pairs.shape.at(1);
  const bool scatter = K >= 4;
  const bool baseline = data.has("pair_correlation/baseline/pairs");
  // The normalised h(r) of fine histogram row i of `prefix`, with its errors.
  struct Row {
    analysis::PairCorrelation g;
    std::vector<double> error;
    analysis::PairHistogram hist;
  };
  auto row = [&](const std::string& prefix, std::size_t i) {
    Row r;
    r.hist = analysis::make_pair_histogram(options_);
    r.hist.pairs = slice(data.at(prefix + "pairs").data, i, nb);
    r.hist.ideal = slice(data.at(prefix + "ideal").data, i, nb);
    r.hist.variance = slice(data.at(prefix + "variance").data, i, nb);
    r.hist.snapshots = static_cast<std::size_t>(data.at(prefix + "snapshots").data.at(i));
    r.g = analysis::normalise_pairs(r.hist, options_);
    const auto& hs = data.at(prefix + "h_sum").data;
    const auto& hs2 = data.at(prefix + "h_sum_squares").data;
    for (std::size_t b = 0; b < nb; ++b)
      r.error.push_back(scatter ? scatter_error(hs[i * nb + b], hs2[i * nb + b], K)
                                : r.g.h_error[b]);
    return r;
  };

  std::vector<double> r, time, value, error, error_binomial, offset, offset_error;
  std::vector<Row> rows;
  for (std::size_t i = 0; i < nt; ++i) {
    Row x = row("pair_correlation/", i);
    if (i == 0) r = x.g.r;
    const std::vector<double>& win = plan_.samples.at(i);
    double tm = 0;
    for (double t : win) tm += t / win.size();
    time.push_back(tm);
    value.insert(value.end(), x.g.h.begin(), x.g.h.end());
    error_binomial.insert(error_binomial.end(), x.g.h_error.begin(), x.g.h_error.end());
    error.insert(error.end(), x.error.begin(), x.error.end());
    offset.push_back(x.g.offset);
    offset_error.push_back(x.g.offset_error);
    rows.push_back(std::move(x));
  }
  const std::string g = "/results/pair_correlation/";
  w.write_array(g + "r", r, {nb}, "sigma");
  w.write_array(g + "time", time, {nt}, "tau0");
  w.write_array(g + "value", value, {nt, nb}, "1");
  w.write_array(g + "error", error, {nt, nb}, "1");
  w.write_array(g + "error_binomial", error_binomial, {nt, nb}, "1");
  w.write_array(g + "offset", offset, {nt}, "1");
  w.write_array(g + "offset_error", offset_error, {nt}, "1");
  w.write_array(g + "snapshots", data.at("pair_correlation/snapshots").data, {nt}, "1");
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
                        "<= max(0.25, L / 3200) sigma) above");
  if (plan_.t_exit > 0) {
    w.set_attribute(g + "time", "grid", "fronts");
    w.set_attribute(g + "time", "front_speed", plan_.front_speed);
    w.set_attribute(g + "time", "t_exit", plan_.t_exit);
  } else {
    w.set_attribute(g + "time", "grid", "explicit");
  }
  Row base;
  if (baseline) {
    base = row("pair_correlation/baseline/", 0);
    w.write_array(g + "baseline/value", base.g.h, {nb}, "1");
    w.write_array(g + "baseline/error", base.error, {nb}, "1");
    w.write_array(g + "baseline/time",
                  std::vector<double>{plan_.baseline.front(), plan_.baseline.back()}, {2}, "tau0");
    w.set_attribute(g + "baseline/value", "definition",
                    "h_I(r) of the steady state at A_I, sampled before the quench in the same "
                    "realizations");
  }
  summary["pair_correlation"] = {{"times", nt},
                                 {"grid", plan_.t_exit > 0 ? "fronts" : "explicit"},
                                 {"baseline", baseline}};

  const std::size_t nw = wide_.size();
  if (nw == 0 || !data.has("pair_correlation/wide/h_sum")) return;
  // Wide bins: pair-weighted mean distance, pooled value, errors, baseline and Delta h.
  std::vector<double> wr(nw), lo(nw), hi(nw);
  const std::vector<double> e0 = analysis::sum_into(wide_, rows.front().hist.ideal);
  for (std::size_t j = 0; j < nw; ++j) {
    double sw = 0, swr = 0;
    for (std::size_t b = wide_.first[j]; b < wide_.first[j + 1]; ++b) {
      sw += rows.front().hist.ideal[b];
      swr += rows.front().hist.ideal[b] * r[b];
    }
    wr[j] = sw > 0 ? swr / sw : 0.5 * (wide_.lower(j) + wide_.upper(j));
    lo[j] = wide_.lower(j);
    hi[j] = wide_.upper(j);
  }
  auto wide_value = [&](const Row& x, std::vector<double>& v, std::vector<double>& binomial) {
    const std::vector<double> n = analysis::sum_into(wide_, x.hist.pairs),
                              e = analysis::sum_into(wide_, x.hist.ideal),
                              var = analysis::sum_into(wide_, x.hist.variance);
    v = ratio_minus_one(n, e);
    binomial.resize(nw);
    for (std::size_t j = 0; j < nw; ++j) binomial[j] = e[j] > 0 ? std::sqrt(var[j]) / e[j] : 0.0;
  };
  const auto& whs = data.at("pair_correlation/wide/h_sum").data;
  const auto& whs2 = data.at("pair_correlation/wide/h_sum_squares").data;
  std::vector<double> wvalue, werror;
  std::vector<std::vector<double>> wbinomial(nt);
  for (std::size_t i = 0; i < nt; ++i) {
    std::vector<double> v;
    wide_value(rows[i], v, wbinomial[i]);
    wvalue.insert(wvalue.end(), v.begin(), v.end());
    for (std::size_t j = 0; j < nw; ++j)
      werror.push_back(scatter ? scatter_error(whs[i * nw + j], whs2[i * nw + j], K)
                               : wbinomial[i][j]);
  }
  const std::string gw = g + "wide/";
  w.write_array(gw + "r", wr, {nw}, "sigma");
  w.write_array(gw + "r_lower", lo, {nw}, "sigma");
  w.write_array(gw + "r_upper", hi, {nw}, "sigma");
  w.write_array(gw + "value", wvalue, {nt, nw}, "1");
  w.write_array(gw + "error", werror, {nt, nw}, "1");
  w.set_attribute(gw + "r", "definition", "pair-weighted mean distance of each wide bin");
  if (!baseline) return;

  std::vector<double> bvalue, bbinomial, berror(nw);
  wide_value(base, bvalue, bbinomial);
  const auto& bs = data.at("pair_correlation/wide/baseline_sum").data;
  const auto& bs2 = data.at("pair_correlation/wide/baseline_sum_squares").data;
  for (std::size_t j = 0; j < nw; ++j)
    berror[j] = scatter ? scatter_error(bs[j], bs2[j], K) : bbinomial[j];
  w.write_array(gw + "baseline", bvalue, {nw}, "1");
  w.write_array(gw + "baseline_error", berror, {nw}, "1");

  // Delta h: mean over realizations of the paired differences; covariance of that mean from
  // their scatter (K >= 4), else the binomial errors of both terms on the diagonal.
  const auto& ds = data.at("pair_correlation/wide/delta_sum").data;
  const auto& dout = data.at("pair_correlation/wide/delta_outer").data;
  std::vector<double> delta(nt * nw), derror(nt * nw), cov(nt * nw * nw, 0.0), doffset(nt);
  const double r_max = correlation_r_max(scene_);
  const double outer = r_max - std::max(options_.dr, 0.05 * r_max);
  for (std::size_t i = 0; i < nt; ++i) {
    for (std::size_t a = 0; a < nw; ++a) delta[i * nw + a] = ds[i * nw + a] / K;
    for (std::size_t a = 0; a < nw; ++a)
      for (std::size_t b = 0; b < nw; ++b) {
        double c = 0;
        if (scatter) {
          const double ma = delta[i * nw + a], mb = delta[i * nw + b];
          c = (dout[(i * nw + a) * nw + b] / K - ma * mb) / (K - 1);
        } else if (a == b) {
          c = wbinomial[i][a] * wbinomial[i][a] + bbinomial[a] * bbinomial[a];
        }
        cov[(i * nw + a) * nw + b] = c;
      }
    double sw = 0, swd = 0;
    for (std::size_t a = 0; a < nw; ++a) {
      derror[i * nw + a] = std::sqrt(std::max(0.0, cov[(i * nw + a) * nw + a]));
      if (lo[a] >= outer) {
        sw += e0[a];
        swd += e0[a] * delta[i * nw + a];
      }
    }
    doffset[i] = sw > 0 ? swd / sw : 0.0;
  }
  w.write_array(gw + "delta", delta, {nt, nw}, "1");
  w.write_array(gw + "delta_error", derror, {nt, nw}, "1");
  w.write_array(gw + "delta_covariance", cov, {nt, nw, nw}, "1");
  w.write_array(gw + "delta_offset", doffset, {nt}, "1");
  w.set_attribute(gw + "delta", "definition",
                  "Delta h(r, t) = h(r, t) - h_I(r), paired per realization, mean over "
                  "realizations; no offset subtracted");
  write_branch_independence(data, w, summary);
  w.set_attribute(gw + "delta_covariance", "method",
                  scatter ? "covariance of the mean over realizations (scatter of the paired "
                            "differences)"
                          : "binomial pair-count errors on the diagonal (fewer than 4 realizations)");
}

}  // namespace shaker::observe
