// Fronts in h(r, t): the rightmost significant extremum per time, fronts as monotone
// sequences of extrema, and two boxes' records combined (core/study/bulk_analysis.hpp).
#include <algorithm>
#include <cmath>
#include <limits>

#include "core/analysis/profile_extremum.hpp"
#include "core/study/bulk_analysis.hpp"

namespace shaker::study {

namespace {
/// Every significant extremum of Delta h at correlation time i (rightmost first).
std::vector<analysis::ProfileExtremum> extrema_of_delta(const CorrelationData& c, std::size_t i,
                                                        const ExtremumOptions& o) {
  analysis::ExtremumSearch search;
  search.r_min = o.r_min;
  search.n_sigma = o.n_sigma;
  search.curvature_sigma = o.curvature_sigma;
  search.width_factor = o.width_factor;
  // A bin with no spread at all (identical realizations) would get infinite weight: it gets
  // the smallest variance of the row.
  std::vector<double> cov = c.delta_covariance[i];
  const std::size_t nw = c.wide_r.size();
  double floor = std::numeric_limits<double>::infinity();
  for (std::size_t j = 0; j < nw; ++j)
    if (cov[j * nw + j] > 0) floor = std::min(floor, cov[j * nw + j]);
  if (!std::isfinite(floor)) return {};
  for (std::size_t j = 0; j < nw; ++j)
    if (!(cov[j * nw + j] > 0)) cov[j * nw + j] = floor;
  return analysis::significant_extrema(c.wide_r, c.delta[i], cov, search);
}
}  // namespace

ExtremumTrack track_extremum(const CorrelationData& c, const ExtremumOptions& o,
                             ExtremumKind kind) {
  ExtremumTrack e;
  e.searched = c.t.size();
  if (c.has_delta()) {
    e.method = "delta_wide";
    for (std::size_t i = 0; i < c.t.size(); ++i) {
      const std::vector<analysis::ProfileExtremum> x = extrema_of_delta(c, i, o);
      const auto it = std::find_if(x.begin(), x.end(), [&](const analysis::ProfileExtremum& p) {
        return kind == ExtremumKind::any || p.is_maximum == (kind == ExtremumKind::maximum);
      });
      if (it == x.end()) continue;
      e.t.push_back(c.t[i]);
      e.r.push_back(it->r);
      e.r_error.push_back(it->r_error);
      e.h.push_back(it->h);
      e.h_error.push_back(it->h_error);
      e.significance.push_back(it->significance);
      e.half_window.push_back(it->half_window);
      e.is_maximum.push_back(it->is_maximum ? 1 : 0);
      e.extrema.push_back(static_cast<int>(x.size()));
    }
    return e;
  }
  e.method = "fine_offset";
  for (std::size_t i = 0; i < c.t.size(); ++i) {
    std::vector<double> h = c.h[i], err = c.error[i];
    if (o.subtract_offset)
      for (double& x : h) x -= c.offset[i];
    // Bins without any spread over realizations (empty bins at r < sigma) get the smallest
    // positive error of the row: the fit needs sigma > 0.
    double floor = std::numeric_limits<double>::infinity();
    for (double x : err)
      if (x > 0) floor = std::min(floor, x);
    if (!std::isfinite(floor)) continue;
    for (double& x : err) x = x > 0 ? x : floor;
    const analysis::Extremum x =
        analysis::rightmost_extremum(c.r, h, err, o.r_min, o.half_width, o.n_sigma);
    if (!x.found || !(x.r > 0)) continue;
    if (kind != ExtremumKind::any && x.is_maximum != (kind == ExtremumKind::maximum)) continue;
    e.t.push_back(c.t[i]);
    e.r.push_back(x.r);
    e.r_error.push_back(x.r_error);
    e.h.push_back(x.h);
    e.h_error.push_back(x.h_error);
    e.significance.push_back(x.h_error > 0 ? std::abs(x.h) / x.h_error : 0.0);
    e.half_window.push_back(o.half_width);
    e.is_maximum.push_back(x.is_maximum ? 1 : 0);
    e.extrema.push_back(1);
  }
  return e;
}

ExtremumTrack track_front(const CorrelationData& c, const ExtremumOptions& o, bool maxima) {
  ExtremumTrack e;
  e.searched = c.t.size();
  e.method = c.has_delta() ? "delta_wide" : "fine_offset";
  if (!c.has_delta()) return track_extremum(c, o, maxima ? ExtremumKind::maximum : ExtremumKind::minimum);
  struct Node {
    std::size_t time;
    analysis::ProfileExtremum x;
    int count;
    double score;
    int prev;
  };
  std::vector<Node> nodes;
  for (std::size_t i = 0; i < c.t.size(); ++i)
    for (const auto& x : extrema_of_delta(c, i, o))
      if (x.is_maximum == maxima) nodes.push_back({i, x, 1, x.significance, -1});
  // Longest path through the nodes in time order (nodes are in time order already).
  int best = -1;
  for (std::size_t b = 0; b < nodes.size(); ++b) {
    for (std::size_t a = 0; a < b; ++a) {
      if (nodes[a].time >= nodes[b].time) continue;
      const double tol = 2.0 * std::hypot(nodes[a].x.r_error, nodes[b].x.r_error);
      if (nodes[b].x.r < nodes[a].x.r - tol) continue;
      const int count = nodes[a].count + 1;
      const double score = nodes[a].score + nodes[b].x.significance;
      if (count > nodes[b].count || (count == nodes[b].count && score > nodes[b].score)) {
        nodes[b].count = count;
        nodes[b].score = score;
        nodes[b].prev = static_cast<int>(a);
      }
    }
    if (best < 0 || nodes[b].count > nodes[best].count ||
        (nodes[b].count == nodes[best].count && nodes[b].score > nodes[best].score))
      best = static_cast<int>(b);
  }
  std::vector<const Node*> path;
  for (int k = best; k >= 0; k = nodes[k].prev) path.push_back(&nodes[k]);
  std::reverse(path.begin(), path.end());
  for (const Node* n : path) {
    e.t.push_back(c.t[n->time]);
    e.r.push_back(n->x.r);
    e.r_error.push_back(n->x.r_error);
    e.h.push_back(n->x.h);
    e.h_error.push_back(n->x.h_error);
    e.significance.push_back(n->x.significance);
    e.half_window.push_back(n->x.half_window);
    e.is_maximum.push_back(maxima ? 1 : 0);
    int same_time = 0;
    for (const Node& m : nodes) same_time += m.time == n->time;
    e.extrema.push_back(same_time);
  }
  return e;
}

CorrelationData combine_boxes(const CorrelationData& small, double r_split,
                              const CorrelationData& large) {
  CorrelationData c;
  if (!small.has_delta() || !large.has_delta()) return c;
  // Both boxes' wide bins come from the same rule (start, relative width, fine dr), so they
  // share their edges up to the small box's last bin (which may have absorbed a narrow
  // remainder): the seam is the small box's largest upper edge that is a large-box edge.
  double edge = 0;
  for (std::size_t j = 0; j < small.wide_r.size(); ++j)
    if (small.wide_upper[j] <= r_split * (1 + 1e-12) &&
        std::find(large.wide_lower.begin(), large.wide_lower.end(), small.wide_upper[j]) !=
            large.wide_lower.end())
      edge = std::max(edge, small.wide_upper[j]);
  std::vector<std::size_t> from_small, from_large, large_below;
  for (std::size_t j = 0; j < small.wide_r.size(); ++j)
    if (small.wide_upper[j] <= edge) from_small.push_back(j);
  for (std::size_t j = 0; j < large.wide_r.size(); ++j)
    (large.wide_lower[j] >= edge ? from_large : large_below).push_back(j);
  if (large_below.size() != from_small.size()) return c;  // not the same bins: no combination
  const std::size_t ns = from_small.size(), nl = from_large.size(), n = ns + nl;
  for (std::size_t j : from_small) {
    c.wide_r.push_back(small.wide_r[j]);
    c.wide_lower.push_back(small.wide_lower[j]);
    c.wide_upper.push_back(small.wide_upper[j]);
  }
  for (std::size_t j : from_large) {
    c.wide_r.push_back(large.wide_r[j]);
    c.wide_lower.push_back(large.wide_lower[j]);
    c.wide_upper.push_back(large.wide_upper[j]);
  }
  const std::size_t ws = small.wide_r.size(), wl = large.wide_r.size();
  for (std::size_t i = 0; i < large.t.size(); ++i) {
    const double t = large.t[i];
    std::size_t k = small.t.size();
    for (std::size_t q = 0; q < small.t.size(); ++q)
      if (std::abs(small.t[q] - t) <= 1e-9 * t) k = q;
    std::vector<double> d(n), e(n), cov(n * n, 0.0);
    // Times the small box does not reach: the large box's own bins below the edge.
    const bool both = k < small.t.size();
    if (both) {
      for (std::size_t a = 0; a < ns; ++a) {
        d[a] = small.delta[k][from_small[a]];
        e[a] = small.delta_error[k][from_small[a]];
        for (std::size_t b = 0; b < ns; ++b)
          cov[a * n + b] = small.delta_covariance[k][from_small[a] * ws + from_small[b]];
      }
    } else {
      // The large box's own bins below the seam: the same edges.
      for (std::size_t a = 0; a < ns; ++a) {
        d[a] = large.delta[i][large_below[a]];
        e[a] = large.delta_error[i][large_below[a]];
        for (std::size_t b = 0; b < ns; ++b)
          cov[a * n + b] = large.delta_covariance[i][large_below[a] * wl + large_below[b]];
      }
    }
    for (std::size_t a = 0; a < nl; ++a) {
      d[ns + a] = large.delta[i][from_large[a]];
      e[ns + a] = large.delta_error[i][from_large[a]];
      for (std::size_t b = 0; b < nl; ++b)
        cov[(ns + a) * n + ns + b] = large.delta_covariance[i][from_large[a] * wl + from_large[b]];
    }
    c.t.push_back(t);
    c.delta.push_back(d);
    c.delta_error.push_back(e);
    c.delta_covariance.push_back(cov);
    c.offset.push_back(0.0);
    c.offset_error.push_back(0.0);
  }
  return c;
}

}  // namespace shaker::study
