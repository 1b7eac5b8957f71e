#include "core/scene/scene.hpp"

namespace shaker {

const char* to_string(Geometry g) { return g == Geometry::bulk ? "bulk" : "slit"; }
const char* to_string(EngineKind e) {
  return e == EngineKind::event_driven ? "event-driven" : "soft";
}

}  // namespace shaker
