#include "core/pedmd/tile_partition.hpp"

#include <algorithm>
#include <limits>
#include <stdexcept>

namespace shaker::pedmd {

TilePartition::TilePartition(int nx, int ny, bool periodic_x, int halo, int a, int b)
    : x_(nx, periodic_x, halo, a), y_(ny, true, halo, b) {
  link();
}

TilePartition::TilePartition(StripPartition x, StripPartition y) : x_(std::move(x)), y_(std::move(y)) {
  if (x_.halo() != y_.halo()) throw std::invalid_argument("TilePartition: the axes' halos differ");
  link();
}

void TilePartition::link() {
  const int D = domains();
  neighbour_.assign(static_cast<std::size_t>(D) * direction_count, -1);
  auto step = [](const StripPartition& p, int i, int delta) {
    if (delta == 0) return i;
    if (delta < 0) return p.has_left(i) ? p.left(i) : -1;
    return p.has_right(i) ? p.right(i) : -1;
  };
  for (int d = 0; d < D; ++d)
    for (int k = 0; k < direction_count; ++k) {
      if (k == self_direction) continue;
      const int a = step(x_, tile_x(d), direction_dx(k));
      const int b = step(y_, tile_y(d), direction_dy(k));
      if (a >= 0 && b >= 0) neighbour_[static_cast<std::size_t>(d) * direction_count + k] = a + tiles_x() * b;
    }
}

std::vector<int> TilePartition::neighbours(int d) const {
  std::vector<int> out;
  for (int k = 0; k < direction_count; ++k) {
    const int e = neighbour(d, k);
    if (e >= 0 && e != d && std::find(out.begin(), out.end(), e) == out.end()) out.push_back(e);
  }
  return out;
}

namespace {
// The model's per-event costs (docs/parallel.md, "Scaling model"): bookkeeping o, refresh and
// check r per halo event (the band lists and owned copies at the end of the window included:
// 0.56 for strips, 0.69 for 4 x 4 tiles, whose refresh reads up to eight neighbours' lists),
// failed windows phi per 800 cells of boundary.
constexpr double model_o = 0.027, model_r_strips = 0.56, model_r_tiles = 0.69, model_phi_per_800 = 0.0024;

double tile_cost(int nx, int ny, int halo, int a, int b, bool periodic_x) {
  const double w = static_cast<double>(nx) / a, v = static_cast<double>(ny) / b;
  const double hx = a > 1 ? 2.0 * halo : 0.0, hy = b > 1 ? 2.0 * halo : 0.0;
  const double fh = ((w + hx) * (v + hy) - w * v) / (w * v);
  const double cuts_x = a > 1 ? (periodic_x ? a : a - 1) : 0, cuts_y = b > 1 ? b : 0;
  const double boundary = cuts_x * ny + cuts_y * nx;
  const double phi = model_phi_per_800 * boundary / 800.0;
  const double r = a > 1 && b > 1 ? model_r_tiles : model_r_strips;
  return (1 + model_o) * (1 + fh) * (1 + phi) + r * fh;
}
}  // namespace

std::array<int, 2> choose_tile_grid(int nx, int ny, int halo, int domains) {
  const int min_w = 2 * halo + 2;
  for (int p = std::max(1, domains); p > 1; --p) {
    double best = std::numeric_limits<double>::infinity();
    std::array<int, 2> grid{0, 0};
    for (int a = p; a >= 1; --a) {  // more columns first: the tie goes to strips
      if (p % a) continue;
      const int b = p / a;
      if ((a > 1 && nx / a < min_w) || (b > 1 && ny / b < min_w)) continue;
      const double c = tile_cost(nx, ny, halo, a, b, true);
      if (c < best - 1e-12) {
        best = c;
        grid = {a, b};
      }
    }
    if (grid[0] > 0) return grid;
  }
  return {1, 1};
}

}  // namespace shaker::pedmd
