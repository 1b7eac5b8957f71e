#include "core/observe/stress_profile_observer.hpp"

#include <algorithm>
#include <cmath>

#include "core/analysis/block_profile.hpp"
#include "core/io/h5md_writer.hpp"

namespace shaker::observe {

namespace {

constexpr const char* pressure_unit = "m / tau0^2";  // 2-D pressure: force per length

/// Row layout of one time block: 4 scalars, then 4 arrays of `bins`.
enum Column : std::size_t { duration, samples, wall_impulse, virial, head };
std::size_t stride(std::size_t bins) { return head + 4 * bins; }

nlohmann::json measured(double v, double e) {
  return {{"value", json_number(v)}, {"error", json_number(e)}};
}

nlohmann::json to_json(const analysis::ProfileTest& t) {
  return {{"chi2", json_number(t.chi2)},
          {"dof", t.dof},
          {"groups", t.groups},
          {"p_value", json_number(t.p_value)},
          {"chi2_diagonal", json_number(t.chi2_diagonal)},
          {"dof_diagonal", t.dof_diagonal},
          {"constant", measured(t.constant, t.constant_error)}};
}

}  // namespace

StressProfileObserver::StressProfileObserver(const Scene& scene)
    : scene_(scene),
      bins_(static_cast<std::size_t>(scene.observers.stress_profile_bins)),
      inv_h_(static_cast<double>(scene.observers.stress_profile_bins) / scene.Lx) {}

std::size_t StressProfileObserver::samples_per_block() const {
  const double per_block = scene_.protocol.time / blocks;
  return static_cast<std::size_t>(
      std::max(1LL, std::llround(per_block / scene_.observers.stress_profile_interval)));
}

std::vector<double> StressProfileObserver::snapshot_times() const {
  // The same number of samples in every block, evenly spread (the block's kinetic mean then
  // weighs its time uniformly).
  // As (k + 1/2) dt with dt = time / (16 m), the form of the time series' bin centres, so that
  // with dt = protocol.sample_interval both observers stop at the same times.
  const std::size_t n = blocks * samples_per_block();
  const double dt = scene_.protocol.time / static_cast<double>(n);
  std::vector<double> t;
  for (std::size_t k = 0; k < n; ++k) t.push_back(k * dt + 0.5 * dt);
  return t;
}

std::vector<double> StressProfileObserver::tally_times() const {
  std::vector<double> t;
  for (std::size_t b = 1; b <= blocks; ++b) t.push_back(scene_.protocol.time * b / blocks);
  return t;
}

std::size_t StressProfileObserver::block_of(double t) const {
  const double u = std::floor(t / scene_.protocol.time * blocks);
  return static_cast<std::size_t>(std::clamp(u, 0.0, double(blocks - 1)));
}

void StressProfileObserver::begin(const RealizationInfo&) {
  pending_ = CollisionalStressBins(static_cast<int>(bins_), scene_.Lx, scene_.periodic_x());
  rows_.assign(blocks * stride(bins_), 0.0);
  for (std::size_t b = 0; b < blocks; ++b)
    rows_[b * stride(bins_) + duration] = scene_.protocol.time / blocks;
}

void StressProfileObserver::on_tally(double t_begin, double t_end, const Tally& tally) {
  // Stops include every block end, so (t_begin, t_end] lies in one block; the engine has added
  // that interval's collisions to pending_ by now (Engine::collect_collisional_stress).
  double* r = rows_.data() + block_of(0.5 * (t_begin + t_end)) * stride(bins_);
  r[wall_impulse] += tally.wall_impulse;
  r[virial] += tally.virial;
  double* xx = r + head + 2 * bins_;
  double* yy = r + head + 3 * bins_;
  for (std::size_t k = 0; k < bins_; ++k) {
    xx[k] += pending_.xx()[k];
    yy[k] += pending_.yy()[k];
  }
  pending_.clear();
}

void StressProfileObserver::on_snapshot(const ParticleSnapshot& snap) {
  double* r = rows_.data() + block_of(snap.time) * stride(bins_);
  r[samples] += 1.0;
  double* xx = r + head;
  double* yy = r + head + bins_;
  const long last = static_cast<long>(bins_) - 1;
  for (std::size_t i = 0; i < snap.size(); ++i) {
    // Centres lie in [0, Lx) (bulk, wrapped) or [sigma/2, Lx - sigma/2] (slit).
    const long k = std::clamp(static_cast<long>(std::floor(snap.x[i] * inv_h_)), 0L, last);
    xx[k] += scene_.mass * snap.vx[i] * snap.vx[i];
    yy[k] += scene_.mass * snap.vy[i] * snap.vy[i];
  }
}

bool StressProfileObserver::save_progress(io::ByteSink& out) const {
  // Checkpoint times are tally boundaries: on_tally has just moved the deposit into rows_.
  out.put_vector(pending_.xx());
  out.put_vector(pending_.yy());
  out.put_vector(rows_);
  for (double v : pending_.xx()) if (v != 0) return false;
  for (double v : pending_.yy()) if (v != 0) return false;
  return true;
}

void StressProfileObserver::restore_progress(io::ByteSource& in) {
  (void)in.get_vector<double>();
  (void)in.get_vector<double>();
  in.get_vector(rows_);
}

void StressProfileObserver::save(ensemble::EnsembleData& out) const {
  out.append_row("stress_profile/blocks", rows_, {blocks, stride(bins_)},
                 "per block: tau0, 1, m sigma / tau0, m sigma^2 / tau0; per bin: m sigma^2 / "
                 "tau0^2 (kinetic sums over samples), m sigma^2 / tau0 (collisional deposits)");
}

StressProfileObserver::Blocks StressProfileObserver::blocks_of(const Scene& scene,
                                                               const std::vector<double>& rows) {
  Blocks out;
  const std::size_t p = static_cast<std::size_t>(scene.observers.stress_profile_bins);
  const std::size_t w = stride(p);
  const double a_bin = scene.area() / static_cast<double>(p);
  for (std::size_t k = 0; k + w <= rows.size(); k += w) {
    const double* r = rows.data() + k;
    const double dt = r[duration], ns = r[samples];
    if (!(dt > 0) || !(ns > 0)) continue;
    std::vector<double> kx(p), ky(p), cx(p), cy(p), tx(p), ty(p);
    double kinetic = 0;
    for (std::size_t b = 0; b < p; ++b) {
      kx[b] = r[head + b] / (ns * a_bin);
      ky[b] = r[head + p + b] / (ns * a_bin);
      cx[b] = r[head + 2 * p + b] / (dt * a_bin);
      cy[b] = r[head + 3 * p + b] / (dt * a_bin);
      tx[b] = kx[b] + cx[b];
      ty[b] = ky[b] + cy[b];
      kinetic += r[head + b] + r[head + p + b];
    }
    out.xx_kinetic.push_back(std::move(kx));
    out.yy_kinetic.push_back(std::move(ky));
    out.xx_collisional.push_back(std::move(cx));
    out.yy_collisional.push_back(std::move(cy));
    out.xx_total.push_back(std::move(tx));
    out.yy_total.push_back(std::move(ty));
    // P_wall = sum dp . n_w / (2 Ly dt), P_int = sum dp_i . r_ij / (d Lx Ly dt), rho T with
    // T = m <v_xy^2> / d: the definitions of the time series, over this block.
    out.pressure_wall.push_back(r[wall_impulse] / (2.0 * scene.Ly * dt));
    out.pressure_internal.push_back(r[virial] / (2.0 * scene.area() * dt));
    out.rho_temperature.push_back(kinetic / (2.0 * ns * scene.area()));
  }
  return out;
}

void StressProfileObserver::write(const ensemble::EnsembleData& data, int, io::H5mdWriter& w,
                                  nlohmann::json& summary) const {
  const Blocks B = blocks_of(scene_, data.at("stress_profile/blocks").data);
  const std::string g = "/results/stress_profile/";
  const double h = scene_.Lx / static_cast<double>(bins_);
  std::vector<double> x(bins_);
  for (std::size_t b = 0; b < bins_; ++b) x[b] = (b + 0.5) * h;
  w.write_array(g + "x", x, {bins_}, "sigma");
  w.set_attribute(g + "x", "definition", "bin centres; bins of equal width over [0, Lx]");
  const std::pair<const char*, const std::vector<std::vector<double>>*> parts[] = {
      {"xx_kinetic", &B.xx_kinetic},         {"xx_collisional", &B.xx_collisional},
      {"xx_total", &B.xx_total},             {"yy_kinetic", &B.yy_kinetic},
      {"yy_collisional", &B.yy_collisional}, {"yy_total", &B.yy_total}};
  nlohmann::json j;
  j["bins"] = bins_;
  j["blocks"] = B.xx_total.size();
  for (const auto& [name, samples] : parts) {
    const analysis::BlockProfile bp = analysis::block_profile(*samples);
    w.write_array(g + name, bp.mean, {bins_}, pressure_unit);
    w.write_array(g + name + "_error", bp.error, {bins_}, pressure_unit);
    j[std::string(name) + "_mean"] = measured(bp.bin_average, bp.bin_average_error);
  }
  w.set_attribute(g + "xx_kinetic", "definition",
                  "(1/A_bin) <sum_{i in bin} m vx^2>, sampled at snapshots");
  w.set_attribute(g + "xx_collisional", "definition",
                  "(1/(A_bin dt)) sum dp_ix r_ijx f_bin over pair and side-wall collisions "
                  "(Irving-Kirkwood; a wall's impulse from its surface to the centre)");
  w.set_attribute(g + "xx_total", "definition", "xx_kinetic + xx_collisional");
  w.set_attribute(g + "yy_total", "definition", "yy_kinetic + yy_collisional");

  auto scalar = [&](const std::string& name, double v, double e, const char* unit) {
    w.write_array(g + name, std::vector<double>{v}, {}, unit);
    w.write_array(g + name + "_error", std::vector<double>{e}, {}, unit);
  };
  const SampleMean pint = sample_mean(B.pressure_internal), rt = sample_mean(B.rho_temperature);
  scalar("pressure_internal", pint.mean, pint.error, pressure_unit);
  scalar("rho_temperature", rt.mean, rt.error, pressure_unit);
  j["pressure_internal"] = measured(pint.mean, pint.error);
  j["rho_temperature"] = measured(rt.mean, rt.error);
  for (const char* q : {"xx", "yy"}) {
    const analysis::BlockProfile bp =
        analysis::block_profile(std::string(q) == "xx" ? B.xx_total : B.yy_total);
    scalar(std::string(q) + "_mean", bp.bin_average, bp.bin_average_error, pressure_unit);
  }

  // Uniformity of each total (momentum balance: P_xx(x) uniform; in the bulk P_yy(x) too).
  auto write_test = [&](const std::string& name, const analysis::ProfileTest& t) {
    w.write_array(g + name + "/chi2", std::vector<double>{t.chi2}, {}, "1");
    w.write_array(g + name + "/dof", std::vector<double>{double(t.dof)}, {}, "1");
    w.write_array(g + name + "/chi2_diagonal", std::vector<double>{t.chi2_diagonal}, {}, "1");
    w.write_array(g + name + "/dof_diagonal", std::vector<double>{double(t.dof_diagonal)}, {},
                  "1");
    w.set_attribute(g + name + "/chi2", "definition",
                    "covariance chi2 over bins merged into `groups` groups, Hartlap-corrected "
                    "(core/analysis/block_profile.hpp)");
    w.write_array(g + name + "/groups", std::vector<double>{double(t.groups)}, {}, "1");
    w.write_array(g + name + "/p_value", std::vector<double>{t.p_value}, {}, "1");
    j[name] = to_json(t);
  };
  write_test("uniform_xx", analysis::test_uniform(B.xx_total));
  write_test("uniform_yy", analysis::test_uniform(B.yy_total));

  std::vector<std::vector<double>> diff;
  std::vector<double> mean_diff;
  if (scene_.geometry == Geometry::slit) {
    // Balance with the walls: P_xx(x) - P_wall, block by block (their common fluctuations
    // cancel), in every bin and in the bin average.
    const SampleMean pw = sample_mean(B.pressure_wall);
    scalar("pressure_wall", pw.mean, pw.error, pressure_unit);
    j["pressure_wall"] = measured(pw.mean, pw.error);
    for (std::size_t k = 0; k < B.xx_total.size(); ++k) {
      std::vector<double> d(B.xx_total[k]);
      double m = 0;
      for (double& v : d) {
        v -= B.pressure_wall[k];
        m += v / double(bins_);
      }
      diff.push_back(std::move(d));
      mean_diff.push_back(m);
    }
  } else {
    // Isotropy of the bulk: P_xx(x) - P_yy(x), block by block.
    for (std::size_t k = 0; k < B.xx_total.size(); ++k) {
      std::vector<double> d(bins_);
      double m = 0;
      for (std::size_t b = 0; b < bins_; ++b) {
        d[b] = B.xx_total[k][b] - B.yy_total[k][b];
        m += d[b] / double(bins_);
      }
      diff.push_back(std::move(d));
      mean_diff.push_back(m);
    }
  }
  const std::string balance = scene_.geometry == Geometry::slit ? "balance" : "isotropy";
  write_test(balance, analysis::test_zero(diff));
  const SampleMean md = sample_mean(mean_diff);
  w.write_array(g + balance + "/residual", std::vector<double>{md.mean}, {}, pressure_unit);
  w.write_array(g + balance + "/residual_error", std::vector<double>{md.error}, {},
                pressure_unit);
  w.set_attribute(g + balance + "/residual", "definition",
                  scene_.geometry == Geometry::slit
                      ? "bin average of P_xx(x) - P_wall (momentum balance: 0)"
                      : "bin average of P_xx(x) - P_yy(x) (isotropy: 0)");
  j[balance]["residual"] = measured(md.mean, md.error);
  w.set_attribute(g + "x", "kinetic_part",
                  "sampled at " + std::to_string(samples_per_block()) +
                      " evenly spread snapshots per time block (16 blocks per realization)");
  summary["stress_profile"] = j;
}

}  // namespace shaker::observe
