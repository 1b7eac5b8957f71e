#include "core/analysis/voronoi_density.hpp"

#include <algorithm>
#include <cmath>
#include <limits>
#include <stdexcept>
#include <voro++.hh>

namespace shaker::analysis {
namespace {

void check_input(std::span<const double> x, std::span<const double> y, const VoronoiOptions& o,
                 const char* who) {
  if (x.size() != y.size() || x.empty()) {
    throw std::invalid_argument(std::string(who) + ": x and y must be non-empty, equal sizes");
  }
  if (!(o.lx > 0.0) || !(o.ly > 0.0)) throw std::invalid_argument(std::string(who) + ": box <= 0");
}

double wrap(double v, double l) {
  const double w = v - l * std::floor(v / l);
  return w >= l ? 0.0 : w;  // v slightly below 0 can round up to l
}

/// Convex polygon (vertices relative to its site), clipped by half-planes.
class Polygon {
 public:
  void rectangle(double x0, double x1, double y0, double y1) {
    v_.assign({x0, y0, x1, y0, x1, y1, x0, y1});
    radius2_ = 0.0;
    for (std::size_t k = 0; k < v_.size(); k += 2) {
      radius2_ = std::max(radius2_, v_[k] * v_[k] + v_[k + 1] * v_[k + 1]);
    }
  }
  /// Largest squared distance of a vertex from the site.
  double radius2() const { return radius2_; }

  /// Keeps {p : p . d <= |d|^2 / 2}, the side of the bisector of the site and site + d.
  void clip(double dx, double dy) {
    const double d2 = dx * dx + dy * dy;
    if (!(d2 > 0.0) || 0.25 * d2 >= radius2_) return;  // coincident, or the bisector misses
    const double c = 0.5 * d2;
    const std::size_t n = v_.size() / 2;
    out_.clear();
    bool cut = false;
    for (std::size_t a = 0; a < n; ++a) {
      const std::size_t b = a + 1 == n ? 0 : a + 1;
      const double ax = v_[2 * a], ay = v_[2 * a + 1], bx = v_[2 * b], by = v_[2 * b + 1];
      const double sa = ax * dx + ay * dy - c, sb = bx * dx + by * dy - c;
      if (sa <= 0.0) {
        out_.push_back(ax);
        out_.push_back(ay);
      } else {
        cut = true;
      }
      if ((sa > 0.0) != (sb > 0.0)) {
        const double t = sa / (sa - sb);
        out_.push_back(ax + t * (bx - ax));
        out_.push_back(ay + t * (by - ay));
      }
    }
    if (!cut) return;
    v_.swap(out_);
    radius2_ = 0.0;
    for (std::size_t k = 0; k < v_.size(); k += 2) {
      radius2_ = std::max(radius2_, v_[k] * v_[k] + v_[k + 1] * v_[k + 1]);
    }
  }

  double area() const {
    const std::size_t n = v_.size() / 2;
    double s = 0.0;
    for (std::size_t a = 0; a < n; ++a) {
      const std::size_t b = a + 1 == n ? 0 : a + 1;
      s += v_[2 * a] * v_[2 * b + 1] - v_[2 * b] * v_[2 * a + 1];
    }
    return 0.5 * s;
  }

 private:
  std::vector<double> v_, out_;
  double radius2_ = 0.0;
};

}  // namespace

std::vector<double> voronoi_areas(std::span<const double> x, std::span<const double> y,
                                  const VoronoiOptions& o) {
  check_input(x, y, o, "voronoi_areas");
  const std::size_t n = x.size();
  const bool px = o.periodic_x;
  // Points in a cell grid of about two per cell, sorted by cell.
  const double w = std::sqrt(2.0 * o.lx * o.ly / double(n));
  const long ncx = std::max(1L, long(o.lx / w)), ncy = std::max(1L, long(o.ly / w));
  const double wx = o.lx / double(ncx), wy = o.ly / double(ncy);
  std::vector<double> xs(n), ys(n);
  std::vector<std::size_t> cell(n), start(std::size_t(ncx * ncy) + 1, 0), id(n);
  for (std::size_t i = 0; i < n; ++i) {
    double xi = x[i];
    if (px) {
      xi = wrap(xi, o.lx);
    } else if (!(xi >= 0.0 && xi <= o.lx)) {
      throw std::invalid_argument("voronoi_areas: slit point outside [0, lx]");
    }
    const double yi = wrap(y[i], o.ly);
    const long cx = std::min(ncx - 1, long(xi / wx)), cy = std::min(ncy - 1, long(yi / wy));
    cell[i] = std::size_t(cx * ncy + cy);
    ++start[cell[i] + 1];
    xs[i] = xi;
    ys[i] = yi;
  }
  for (std::size_t c = 0; c + 1 < start.size(); ++c) start[c + 1] += start[c];
  {
    std::vector<std::size_t> fill(start.begin(), start.end() - 1);
    for (std::size_t i = 0; i < n; ++i) id[fill[cell[i]]++] = i;
  }
  std::vector<double> area(n, -1.0);
  Polygon poly;
  const double inf = std::numeric_limits<double>::infinity();
  for (long cx = 0; cx < ncx; ++cx) {
    for (long cy = 0; cy < ncy; ++cy) {
      const std::size_t c = std::size_t(cx * ncy + cy);
      for (std::size_t s = start[c]; s < start[c + 1]; ++s) {
        const std::size_t i = id[s];
        const double xi = xs[i], yi = ys[i];
        // The cell lies within half a period of its site in a periodic direction (the
        // bisectors with the site's own images) and between the walls of the slit.
        if (px) {
          poly.rectangle(-0.5 * o.lx, 0.5 * o.lx, -0.5 * o.ly, 0.5 * o.ly);
        } else {
          poly.rectangle(-xi, o.lx - xi, -0.5 * o.ly, 0.5 * o.ly);
        }
        // Rings of cells at Chebyshev distance k, each (cell, periodic image) once; after ring
        // k every unseen point is at least `reach` away, and one that far cannot cut a cell
        // whose vertices all lie within reach / 2 of the site.
        for (long k = 0;; ++k) {
          for (long dx = -k; dx <= k; ++dx) {
            const long qx = cx + dx;
            if (!px && (qx < 0 || qx >= ncx)) continue;
            const long wrap_x = (qx >= 0 ? qx / ncx : -((-qx - 1) / ncx) - 1);
            const double shift_x = double(wrap_x) * o.lx;
            const long rx = qx - wrap_x * ncx;
            const bool edge_x = dx == -k || dx == k;
            for (long dy = -k; dy <= k; dy += (edge_x ? 1 : 2 * k)) {
              const long qy = cy + dy;
              const long wrap_y = (qy >= 0 ? qy / ncy : -((-qy - 1) / ncy) - 1);
              const double shift_y = double(wrap_y) * o.ly;
              const std::size_t q = std::size_t(rx * ncy + (qy - wrap_y * ncy));
              for (std::size_t t = start[q]; t < start[q + 1]; ++t) {
                const std::size_t j = id[t];
                if (j == i && wrap_x == 0 && wrap_y == 0) continue;
                poly.clip(xs[j] + shift_x - xi, ys[j] + shift_y - yi);
              }
              if (k == 0) break;
            }
          }
          const double left = (px || cx - k > 0) ? xi - double(cx - k) * wx : inf;
          const double right = (px || cx + k + 1 < ncx) ? double(cx + k + 1) * wx - xi : inf;
          const double down = yi - double(cy - k) * wy, up = double(cy + k + 1) * wy - yi;
          const double reach = std::min({left, right, down, up});
          if (reach * reach >= 4.0 * poly.radius2()) break;
        }
        area[i] = poly.area();
      }
    }
  }
  if (std::any_of(area.begin(), area.end(), [](double a) { return !(a > 0.0); })) {
    throw std::runtime_error("voronoi_areas: a cell has no area (coincident points?)");
  }
  return area;
}

std::vector<double> voronoi_areas_reference(std::span<const double> x, std::span<const double> y,
                                            const VoronoiOptions& o) {
  check_input(x, y, o, "voronoi_areas_reference");
  const std::size_t n = x.size();
  // About 5 points per voro++ block (its recommended occupancy) in each of nx x ny blocks.
  const double block = std::sqrt(5.0 * o.lx * o.ly / double(n));
  const int nbx = std::max(1, int(o.lx / block)), nby = std::max(1, int(o.ly / block));
  voro::container con(0.0, o.lx, 0.0, o.ly, -0.5, 0.5, nbx, nby, 1, o.periodic_x, true, false, 8);
  for (std::size_t i = 0; i < n; ++i) {
    double xi = x[i], yi = y[i];
    if (o.periodic_x) {
      xi -= o.lx * std::floor(xi / o.lx);
    } else if (!(xi >= 0.0 && xi <= o.lx)) {
      throw std::invalid_argument("voronoi_areas: slit point outside [0, lx]");
    } else {
      // voro++ drops a point at x = bx of a non-periodic container (its block index is nx);
      // a point on the wall moves inside by 1e-14 lx, far below any physical length.
      xi = std::min(xi, o.lx * (1.0 - 1e-14));
    }
    yi -= o.ly * std::floor(yi / o.ly);
    con.put(int(i), xi, yi, 0.0);
  }
  std::vector<double> area(n, -1.0);
  voro::voronoicell cell;
  voro::c_loop_all loop(con);
  if (loop.start()) {
    do {
      if (con.compute_cell(cell, loop)) area[std::size_t(loop.pid())] = cell.volume();
    } while (loop.inc());
  }
  if (std::any_of(area.begin(), area.end(), [](double a) { return !(a > 0.0); })) {
    throw std::runtime_error("voronoi_areas: voro++ failed to compute a cell");
  }
  return area;
}

std::vector<double> voronoi_density(std::span<const double> x, std::span<const double> y,
                                    const VoronoiOptions& options) {
  std::vector<double> d = voronoi_areas(x, y, options);
  for (double& a : d) a = 1.0 / a;
  return d;
}

}  // namespace shaker::analysis
