#pragma once
/// \file
/// Copy-on-first-write journal of one window: the state of every sphere a domain modifies, as
/// it was at the start of the window. Restoring it puts the domain back at the window start
/// (the rare rollback after a failed exactness check, docs/parallel.md).

#include <cstdint>
#include <vector>

#include "core/edmd/sphere.hpp"

namespace shaker::pedmd {

struct UndoEntry {
  edmd::Sphere sphere;
  edmd::Plan plan;
  std::int32_t image_x, image_y;
  std::uint32_t index;
  std::uint8_t known;
};

}  // namespace shaker::pedmd
