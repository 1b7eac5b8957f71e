// The one place that maps a scene's engine choice to an engine (explicit registration).
#include <memory>

#include "core/edmd/edmd_engine.hpp"
#include "core/pedmd/parallel_engine.hpp"
#include "core/run/protocol.hpp"
#include "core/scene/scene_toml.hpp"
#include "core/soft/soft_engine.hpp"

namespace shaker {

std::unique_ptr<Engine> make_engine(const Scene& scene, const ParticleSnapshot& initial,
                                    double phase, const RunOptions& options) {
  switch (scene.engine) {
    case EngineKind::soft_sphere:
      return make_soft_engine(scene, initial, phase, scene.threads);
    case EngineKind::event_driven:
      break;
  }
  if (scene.threads > 1 && options.queue == QueueKind::calendar)
    return pedmd::make_parallel_event_driven_engine(scene, initial, phase, scene.threads,
                                                    options.tiles_x, options.tiles_y);
  edmd::EdmdOptions eo;
  eo.domains = options.domains;
  if (options.queue == QueueKind::reference)
    return std::make_unique<edmd::EventDrivenEngine<edmd::ReferenceQueue>>(scene, initial, phase, eo);
  if (options.queue == QueueKind::heap)
    return std::make_unique<edmd::EventDrivenEngine<edmd::MinHeapQueue>>(scene, initial, phase, eo);
  return std::make_unique<edmd::EventDrivenEngine<edmd::CalendarQueue>>(scene, initial, phase, eo);
}

}  // namespace shaker
