// The one place that maps a scene's engine choice to an engine (explicit registration).
#include <memory>

#include "core/edmd/edmd_engine.hpp"
#include "core/run/protocol.hpp"
#include "core/scene/scene_toml.hpp"

namespace shaker {

std::unique_ptr<Engine> make_engine(const Scene& scene, const ParticleSnapshot& initial,
                                    double phase, const RunOptions& options) {
  if (scene.engine == EngineKind::soft_sphere)
    throw SceneError("run.engine = \"soft\" is not available in this build");
  edmd::EdmdOptions eo;
  eo.domains = options.domains;
  if (options.queue == QueueKind::reference)
    return std::make_unique<edmd::EventDrivenEngine<edmd::ReferenceQueue>>(scene, initial, phase, eo);
  return std::make_unique<edmd::EventDrivenEngine<edmd::MinHeapQueue>>(scene, initial, phase, eo);
}

}  // namespace shaker
