#include "core/observe/msd_observer.hpp"

#include <algorithm>
#include <cmath>
#include <stdexcept>

#include "core/analysis/fft_support.hpp"
#include "core/analysis/msd.hpp"
#include "core/io/h5md_writer.hpp"

namespace shaker::observe {

namespace {
analysis::MsdOptions msd_options(const Scene& s, std::size_t frames) {
  analysis::MsdOptions o;
  o.dt = s.observers.msd_interval;
  o.max_lag = (frames - 1) / 2;
  const double t_max = o.max_lag * o.dt;
  o.fit_t_min = 0.25 * t_max;
  o.fit_t_max = t_max * (1 + 1e-9);
  return o;
}
}  // namespace

MsdObserver::MsdObserver(const Scene& scene)
    : scene_(scene),
      particles_(
          std::min<std::size_t>(scene.N, static_cast<std::size_t>(scene.observers.msd_particles))) {
  frames_ = snapshot_times().size();
}

std::vector<double> MsdObserver::snapshot_times() const {
  const double dt = scene_.observers.msd_interval;
  const auto n = static_cast<std::size_t>(std::floor(scene_.protocol.time / dt + 1e-9)) + 1;
  std::vector<double> t;
  for (std::size_t j = 0; j < n; ++j) t.push_back(j * dt);
  return t;
}

void MsdObserver::on_snapshot(const ParticleSnapshot& snap) {
  if (next_ >= frames_) return;
  // The frames (16 bytes per sphere and frame, 7.7 MB at N = 800 over 300 tau0) are made at the
  // first snapshot, not when the observer is made for write(), in huge pages: fresh 4 kB pages
  // cost ~3.7 ms per MB on a virtual machine (first touch), 2 MB pages a small fraction.
  if (!frames_buf_) frames_buf_ = analysis::detail::grid_buffer(2 * frames_ * particles_);
  double* x = frames_buf_.get() + next_ * particles_;
  double* y = x + frames_ * particles_;
  for (std::size_t i = 0; i < particles_; ++i) {
    x[i] = snap.x[i] + snap.image_x[i] * scene_.Lx;
    y[i] = snap.y[i] + snap.image_y[i] * scene_.Ly;
  }
  ++next_;
}

bool MsdObserver::save_progress(io::ByteSink& out) const {
  // The frames taken so far, x and y of each (the rest of the buffer is not yet written).
  out.put<std::uint64_t>(next_);
  std::vector<double> rows;
  if (frames_buf_) {
    const double* x = frames_buf_.get();
    const double* y = x + frames_ * particles_;
    rows.assign(x, x + next_ * particles_);
    rows.insert(rows.end(), y, y + next_ * particles_);
  }
  out.put_vector(rows);
  return true;
}

void MsdObserver::restore_progress(io::ByteSource& in) {
  next_ = in.get<std::uint64_t>();
  const std::vector<double> rows = in.get_vector<double>();
  if (next_ == 0) return;
  if (next_ > frames_ || rows.size() != 2 * next_ * particles_)
    throw std::runtime_error("checkpoint: MSD frames do not match the scene");
  frames_buf_ = analysis::detail::grid_buffer(2 * frames_ * particles_);
  std::copy(rows.begin(), rows.begin() + next_ * particles_, frames_buf_.get());
  std::copy(rows.begin() + next_ * particles_, rows.end(), frames_buf_.get() + frames_ * particles_);
}

void MsdObserver::save(ensemble::EnsembleData& out) const {
  const analysis::MsdOptions o = msd_options(scene_, frames_);
  const std::size_t n = frames_ * particles_;
  std::vector<double> zeros;  // a realization without frames (never in a run) stores zeros
  if (!frames_buf_) zeros.assign(2 * n, 0.0);
  const double* x = frames_buf_ ? frames_buf_.get() : zeros.data();
  const analysis::Msd m = analysis::mean_squared_displacement(
      std::span<const double>(x, n), std::span<const double>(x + n, n), frames_, o);
  std::vector<double> m2(m.msd.size()), e2(m.msd.size());
  for (std::size_t j = 0; j < m.msd.size(); ++j) {
    m2[j] = m.msd[j] * m.msd[j];
    e2[j] = m.msd_error[j] * m.msd_error[j];
  }
  out.add_sum("msd/sum", m.msd, "sigma^2");
  out.add_sum("msd/sum_squares", m2, "sigma^4");
  out.add_sum("msd/error_squares", e2, "sigma^4");
  out.append_row("msd/diffusion", std::vector<double>{m.d, m.d_error, m.intercept},
                 "sigma^2 / tau0, sigma^2 / tau0, sigma^2");
}

void MsdObserver::write(const ensemble::EnsembleData& data, int K, io::H5mdWriter& w,
                        nlohmann::json& summary) const {
  const auto& sum = data.at("msd/sum").data;
  const auto& e2 = data.at("msd/error_squares").data;
  const auto& dk = data.at("msd/diffusion").data;
  const analysis::MsdOptions o = msd_options(scene_, frames_);
  std::vector<double> t(sum.size()), value(sum.size()), error(sum.size());
  for (std::size_t j = 0; j < sum.size(); ++j) {
    t[j] = j * o.dt;
    value[j] = sum[j] / K;
    error[j] = std::sqrt(e2[j]) / K;
  }
  double d = 0, d2 = 0;
  for (int r = 0; r < K; ++r) {
    d += dk[3 * r] / K;
    d2 += dk[3 * r + 1] * dk[3 * r + 1];
  }
  const double d_error = std::sqrt(d2) / K;
  const std::string g = "/results/msd/";
  w.write_array(g + "time", t, {t.size()}, "tau0");
  w.write_array(g + "value", value, {value.size()}, "sigma^2");
  w.write_array(g + "error", error, {error.size()}, "sigma^2");
  w.write_array(g + "d", std::vector<double>{d}, {}, "sigma^2 / tau0");
  w.write_array(g + "d_error", std::vector<double>{d_error}, {}, "sigma^2 / tau0");
  w.write_array(g + "fit_t_min", std::vector<double>{o.fit_t_min}, {}, "tau0");
  w.write_array(g + "fit_t_max", std::vector<double>{o.max_lag * o.dt}, {}, "tau0");
  w.set_attribute(g + "value", "definition",
                  "MSD(t) = <|r_i(t0 + t) - r_i(t0)|^2>, projected, unwrapped; -> 4 D t");
  summary["diffusion"] = {{"mean", json_number(d)}, {"stderr", json_number(d_error)}};
}

}  // namespace shaker::observe
