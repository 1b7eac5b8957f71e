#include "core/observe/structure_factor_observer.hpp"

#include <algorithm>
#include <cmath>
#include <numbers>

#include "core/analysis/brillouin_peak.hpp"
#include "core/io/h5md_writer.hpp"

namespace shaker::observe {

analysis::StructureFactorOptions StructureFactorObserver::options(const Scene& scene) {
  analysis::StructureFactorOptions o;
  o.lx = scene.Lx;
  o.ly = scene.Ly;
  o.k_max = scene.observers.structure_factor_k_max;
  return o;
}

StructureFactorObserver::StructureFactorObserver(const Scene& scene)
    : scene_(scene),
      options_(options(scene)),
      sums_(analysis::make_structure_factor_sums(options_)) {}

std::vector<double> StructureFactorObserver::snapshot_times() const {
  const double dt = scene_.observers.structure_factor_interval;
  std::vector<double> t;
  const auto n = static_cast<std::size_t>(std::floor(scene_.protocol.time / dt + 1e-9));
  for (std::size_t j = 0; j < n; ++j) t.push_back((j + 0.5) * dt);
  return t;
}

void StructureFactorObserver::on_snapshot(const ParticleSnapshot& snap) {
  // One workspace for all snapshots of the realization (grid, plan and mode table are made at
  // the first snapshot, not when the observer is made for write()).
  if (!fft_) fft_ = std::make_unique<analysis::StructureFactorFft>(options_);
  fft_->accumulate(snap.x, snap.y, sums_);
}

bool StructureFactorObserver::save_progress(io::ByteSink& out) const {
  out.put_vector(sums_.sum_s);
  out.put_vector(sums_.sum_s2);
  out.put_vector(sums_.sum_k);
  out.put_vector(sums_.modes);
  out.put<std::uint64_t>(sums_.snapshots);
  return true;
}

void StructureFactorObserver::restore_progress(io::ByteSource& in) {
  in.get_vector(sums_.sum_s);
  in.get_vector(sums_.sum_s2);
  in.get_vector(sums_.sum_k);
  in.get_vector(sums_.modes);
  sums_.snapshots = in.get<std::uint64_t>();
}

void StructureFactorObserver::save(ensemble::EnsembleData& out) const {
  std::vector<double> modes(sums_.modes.begin(), sums_.modes.end());
  out.add_sum("structure_factor/sum_s", sums_.sum_s, "1");
  out.add_sum("structure_factor/sum_s2", sums_.sum_s2, "1");
  out.add_sum("structure_factor/sum_k", sums_.sum_k, "1 / sigma");
  out.add_sum("structure_factor/modes", modes, "1");
  out.add_sum("structure_factor/snapshots", std::vector<double>{double(sums_.snapshots)}, "1");
}

void StructureFactorObserver::write(const ensemble::EnsembleData& data, int, io::H5mdWriter& w,
                                    nlohmann::json& summary) const {
  analysis::StructureFactorSums s = analysis::make_structure_factor_sums(options_);
  s.sum_s = data.at("structure_factor/sum_s").data;
  s.sum_s2 = data.at("structure_factor/sum_s2").data;
  s.sum_k = data.at("structure_factor/sum_k").data;
  const auto& m = data.at("structure_factor/modes").data;
  s.modes.assign(m.size(), 0);
  for (std::size_t i = 0; i < m.size(); ++i) s.modes[i] = static_cast<std::size_t>(m[i]);
  s.snapshots = static_cast<std::size_t>(data.at("structure_factor/snapshots").data.at(0));
  const analysis::StructureFactor f = analysis::finish_structure_factor(s, options_);
  const std::string g = "/results/structure_factor/";
  std::vector<double> modes(f.modes.begin(), f.modes.end());
  w.write_array(g + "k", f.k, {f.k.size()}, "1 / sigma");
  w.write_array(g + "value", f.s, {f.s.size()}, "1");
  w.write_array(g + "error", f.s_error, {f.s_error.size()}, "1");
  w.write_array(g + "modes", modes, {modes.size()}, "1");
  w.write_array(g + "s0", std::vector<double>{f.s0}, {}, "1");
  w.write_array(g + "s0_error", std::vector<double>{f.s0_error}, {}, "1");
  w.set_attribute(g + "value", "definition", "S(k) = <|rho_k|^2> / N, projected positions");
  summary["structure_factor_k0"] = {{"mean", json_number(f.s0)},
                                    {"stderr", json_number(f.s0_error)}};
}

std::vector<WaveVector> smallest_shells(double lx, double ly, std::size_t shells) {
  const double two_pi = 2 * std::numbers::pi;
  std::vector<WaveVector> all;
  const int n = static_cast<int>(shells) + 2;
  for (int nx = 0; nx <= n; ++nx)
    for (int ny = -n; ny <= n; ++ny) {
      if (nx == 0 && ny <= 0) continue;
      all.push_back({nx, ny, std::hypot(two_pi * nx / lx, two_pi * ny / ly), 0});
    }
  std::stable_sort(all.begin(), all.end(), [](const auto& a, const auto& b) { return a.k < b.k; });
  std::vector<WaveVector> out;
  std::size_t shell = 0;
  for (std::size_t i = 0; i < all.size(); ++i) {
    if (i > 0 && all[i].k > all[i - 1].k * (1 + 1e-9)) ++shell;
    if (shell >= shells) break;
    all[i].shell = shell;
    out.push_back(all[i]);
  }
  return out;
}

DynamicStructureFactorObserver::DynamicStructureFactorObserver(const Scene& scene)
    : scene_(scene),
      modes_(smallest_shells(scene.Lx, scene.Ly,
                             static_cast<std::size_t>(scene.observers.dynamic_shells))) {
  samples_ = snapshot_times().size();
  series_.assign(modes_.size() * samples_ * 2, 0.0);
  for (int j = 0; j < kPhaseSectors; ++j) {
    phase_table_[std::size_t(j)] =
        std::polar(1.0, 2.0 * std::numbers::pi * double(j) / double(kPhaseSectors));
  }
}

std::vector<double> DynamicStructureFactorObserver::snapshot_times() const {
  const double dt = scene_.observers.dynamic_interval;
  const auto n = static_cast<std::size_t>(std::floor(scene_.protocol.time / dt + 1e-9));
  std::vector<double> t;
  for (std::size_t j = 0; j < n; ++j) t.push_back(j * dt);
  return t;
}

namespace {

constexpr double inverse_factorial(int n) {
  double f = 1.0;
  for (int k = 2; k <= n; ++k) f *= k;
  return 1.0 / f;
}

}  // namespace

/// exp(-2 pi i v_k inv_l) for every k, within 1e-15, without a libm call (two sincos per sphere
/// were most of the cost of a sample): w = 64 v inv_l = j + r exactly, |r| <= 1/2, and the
/// phase is conj(table[j mod 64] exp(i phi)), phi = 2 pi r / 64 (|phi| <= 0.05), by Taylor
/// series to phi^8 and phi^9 (remainder < 1e-19). The polynomial runs over all spheres in one
/// loop the compiler vectorises; the table rotation in a second.
void DynamicStructureFactorObserver::phases(std::span<const double> v, double inv_l, double* re,
                                            double* im) {
  const std::size_t n = v.size();
  c_.resize(n);
  s_.resize(n);
  sector_.resize(n);
  double* c = c_.data();
  double* sn = s_.data();
  std::int32_t* sector = sector_.data();
  constexpr double step = 2.0 * std::numbers::pi / double(kPhaseSectors);
  for (std::size_t k = 0; k < n; ++k) {
    const double w = v[k] * inv_l * double(kPhaseSectors), h = w + 0.5;
    std::int32_t j = static_cast<std::int32_t>(h);  // floor(w + 1/2) for |w| < 2^31
    j -= double(j) > h ? 1 : 0;
    const double phi = step * (w - double(j));
    const double p2 = phi * phi;
    double cc = inverse_factorial(8), ss = inverse_factorial(9);
    for (int q = 3; q >= 0; --q) {  // Horner in -phi^2: c = sum_q (-phi^2)^q / (2q)!
      cc = inverse_factorial(2 * q) - p2 * cc;
      ss = inverse_factorial(2 * q + 1) - p2 * ss;
    }
    c[k] = cc;
    sn[k] = ss * phi;
    sector[k] = j & (kPhaseSectors - 1);
  }
  for (std::size_t k = 0; k < n; ++k) {
    const std::complex<double> t = phase_table_[std::size_t(sector[k])];
    re[k] = t.real() * c[k] - t.imag() * sn[k];
    im[k] = -(t.real() * sn[k] + t.imag() * c[k]);
  }
}

void DynamicStructureFactorObserver::on_snapshot(const ParticleSnapshot& snap) {
  if (next_ >= samples_) return;
  // rho_k = sum_j ex_j^nx ey_j^ny with ex = exp(-2 pi i x/Lx), ey = exp(-2 pi i y/Ly): two
  // phases per sphere for all modes instead of one per mode (the powers are small, |n| <= 7).
  using cplx = std::complex<double>;
  int nx_max = 0, ny_max = 0;
  for (const auto& m : modes_) {
    nx_max = std::max(nx_max, m.nx);
    ny_max = std::max(ny_max, std::abs(m.ny));
  }
  sum_.assign(modes_.size(), 0.0);  // scratch kept by the observer: no allocation per sample
  px_.resize(std::size_t(nx_max) + 1);
  py_.resize(std::size_t(ny_max) + 1);
  cplx* sum = sum_.data();
  cplx* px = px_.data();
  cplx* py = py_.data();
  const double inv_lx = 1.0 / scene_.Lx, inv_ly = 1.0 / scene_.Ly;
  px[0] = py[0] = 1.0;
  // Complex products written out: std::complex's operator* calls __muldc3 (the C99 Annex G
  // inf/nan rules) on every product.
  auto mul = [](cplx a, cplx b) {
    return cplx(a.real() * b.real() - a.imag() * b.imag(),
                a.real() * b.imag() + a.imag() * b.real());
  };
  const std::size_t n = snap.size();
  phase_.resize(4 * n);
  double* exr = phase_.data();
  double* exi = exr + n;
  double* eyr = exi + n;
  double* eyi = eyr + n;
  phases(snap.x, inv_lx, exr, exi);
  phases(snap.y, inv_ly, eyr, eyi);
  for (std::size_t i = 0; i < n; ++i) {
    const cplx ex(exr[i], exi[i]), ey(eyr[i], eyi[i]);
    for (int n = 1; n <= nx_max; ++n) px[n] = mul(px[n - 1], ex);
    for (int n = 1; n <= ny_max; ++n) py[n] = mul(py[n - 1], ey);
    for (std::size_t m = 0; m < modes_.size(); ++m) {
      const int ny = modes_[m].ny;
      sum[m] += mul(px[modes_[m].nx], ny >= 0 ? py[ny] : std::conj(py[-ny]));
    }
  }
  for (std::size_t m = 0; m < modes_.size(); ++m) {
    series_[(m * samples_ + next_) * 2] = sum[m].real();
    series_[(m * samples_ + next_) * 2 + 1] = sum[m].imag();
  }
  ++next_;
}

bool DynamicStructureFactorObserver::save_progress(io::ByteSink& out) const {
  out.put_vector(series_);
  out.put<std::uint64_t>(next_);
  return true;
}

void DynamicStructureFactorObserver::restore_progress(io::ByteSource& in) {
  in.get_vector(series_);
  next_ = in.get<std::uint64_t>();
}

void DynamicStructureFactorObserver::save(ensemble::EnsembleData& out) const {
  out.append_row("dynamic_structure_factor/rho_k", series_, {modes_.size(), samples_, 2}, "1");
}

void DynamicStructureFactorObserver::write(const ensemble::EnsembleData& data, int K,
                                           io::H5mdWriter& w, nlohmann::json& summary) const {
  const auto& rows = data.at("dynamic_structure_factor/rho_k").data;
  const std::size_t nm = modes_.size(), nt = samples_;
  const std::size_t shells = modes_.empty() ? 0 : modes_.back().shell + 1;
  std::vector<double> k(shells), vectors(shells), peak(shells), peak_error(shells),
      peak_jackknife(shells), peak_s(shells), found(shells), c(shells), c_error(shells), omega,
      value;
  for (std::size_t sh = 0; sh < shells; ++sh) {
    // Every (realization, wave vector) series of the shell is an independent sample of it.
    std::vector<std::complex<double>> series;
    for (int r = 0; r < K; ++r)
      for (std::size_t m = 0; m < nm; ++m) {
        if (modes_[m].shell != sh) continue;
        k[sh] = modes_[m].k;
        if (r == 0) vectors[sh] += 1;
        const double* p = rows.data() + (static_cast<std::size_t>(r) * nm + m) * nt * 2;
        for (std::size_t j = 0; j < nt; ++j) series.emplace_back(p[2 * j], p[2 * j + 1]);
      }
    analysis::BrillouinPeakOptions bo;
    bo.dt = scene_.observers.dynamic_interval;
    bo.k = k[sh];
    bo.n_particles = scene_.N;
    const analysis::BrillouinPeak b = analysis::brillouin_peak(series, nt, bo);
    if (sh == 0) omega = b.omega_grid;
    value.insert(value.end(), b.s.begin(), b.s.end());
    found[sh] = b.found ? 1.0 : 0.0;
    peak[sh] = b.omega;
    peak_error[sh] = b.omega_error;
    peak_jackknife[sh] = b.jackknife_error;
    c[sh] = b.c;
    c_error[sh] = b.c_error;
    // The largest local maximum of S itself (no smoothing, only omega = 0 excluded: in small
    // boxes it sits a few bins from omega = 0).
    analysis::DynamicStructureFactorOptions o;
    o.dt = bo.dt;
    o.k = k[sh];
    o.n_particles = scene_.N;
    o.omega_min = 0.5 * 2 * std::numbers::pi / (nt * o.dt);
    const analysis::DynamicStructureFactor d = analysis::dynamic_structure_factor(series, nt, o);
    peak_s[sh] = d.found ? d.omega_peak : 0.0;
  }
  // The through-origin fit omega_B = c k over the three lowest shells with a peak (weights
  // 1/sigma_omega^2), kept for comparison only: sound is dispersive here, so this number
  // depends on the box (docs/analysis.md "S(k, omega), c(k)").
  double num = 0, den = 0;
  for (std::size_t sh = 0, used = 0; sh < shells && used < 3; ++sh) {
    if (!(found[sh] > 0) || !(peak_error[sh] > 0)) continue;
    const double wgt = 1.0 / (peak_error[sh] * peak_error[sh]);
    num += wgt * k[sh] * peak[sh];
    den += wgt * k[sh] * k[sh];
    ++used;
  }
  const double c_origin = den > 0 ? num / den : 0.0;
  const double c_origin_error = den > 0 ? 1.0 / std::sqrt(den) : 0.0;
  const std::string g = "/results/dynamic_structure_factor/";
  w.write_array(g + "k", k, {shells}, "1 / sigma");
  w.write_array(g + "vectors", vectors, {shells}, "1");
  w.write_array(g + "omega_peak", peak, {shells}, "1 / tau0");
  w.write_array(g + "omega_peak_error", peak_error, {shells}, "1 / tau0");
  w.write_array(g + "omega_peak_error_jackknife", peak_jackknife, {shells}, "1 / tau0");
  w.write_array(g + "omega_peak_s", peak_s, {shells}, "1 / tau0");
  w.write_array(g + "found", found, {shells}, "1");
  w.write_array(g + "c_shell", c, {shells}, "sigma / tau0");
  w.write_array(g + "c_shell_error", c_error, {shells}, "sigma / tau0");
  w.write_array(g + "omega", omega, {omega.size()}, "1 / tau0");
  w.write_array(g + "value", value, {shells, omega.size()}, "tau0");
  w.write_array(g + "c_origin_fit", std::vector<double>{c_origin}, {}, "sigma / tau0");
  w.write_array(g + "c_origin_fit_error", std::vector<double>{c_origin_error}, {}, "sigma / tau0");
  w.set_attribute(g + "value", "definition",
                  "S(k, omega) folded, Hann window over the whole series, per |k| shell");
  w.set_attribute(g + "c_shell", "definition",
                  "phase velocity omega_B(k) / k, omega_B the maximum of omega^2 S(k, omega)");
  w.set_attribute(g + "c_shell_error", "definition",
                  "grouped jackknife over the shell's series (+) frequency bin / sqrt(12)");
  w.set_attribute(g + "c_origin_fit", "definition",
                  "omega_B = c k through the origin over the 3 lowest shells: depends on the "
                  "box (dispersive sound); c_s is the k -> 0 limit of shaker analyze");
  summary["sound_c_origin_fit"] = {
      {"mean", den > 0 ? json_number(c_origin) : nlohmann::json(nullptr)},
      {"stderr", den > 0 ? json_number(c_origin_error) : nlohmann::json(nullptr)}};
}

}  // namespace shaker::observe
