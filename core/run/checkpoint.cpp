#include "core/run/checkpoint.hpp"

#include <chrono>
#include <csignal>
#include <cstdlib>
#include <cstdio>
#include <fcntl.h>
#include <filesystem>
#include <fstream>
#include <sstream>
#include <unistd.h>

#include "core/run/ranks.hpp"
#include "core/run/stop_signal.hpp"
#include "core/scene/scene_toml.hpp"

namespace shaker {

namespace {

constexpr char magic[8] = {'S', 'H', 'K', 'C', 'K', 'P', 'T', '1'};
// 2: the tally holds the immersed bodies' impulses; the parallel engine's tile grid
constexpr std::uint32_t format_version = 2;

double wall_now() {
  return std::chrono::duration<double>(std::chrono::steady_clock::now().time_since_epoch()).count();
}

void put_snapshot(io::ByteSink& o, const ParticleSnapshot& s) {
  o.put(s.time);
  o.put_vector(s.x); o.put_vector(s.y); o.put_vector(s.z);
  o.put_vector(s.vx); o.put_vector(s.vy); o.put_vector(s.vz);
  o.put_vector(s.image_x); o.put_vector(s.image_y);
}

ParticleSnapshot get_snapshot(io::ByteSource& in) {
  ParticleSnapshot s;
  s.time = in.get<double>();
  in.get_vector(s.x); in.get_vector(s.y); in.get_vector(s.z);
  in.get_vector(s.vx); in.get_vector(s.vy); in.get_vector(s.vz);
  in.get_vector(s.image_x); in.get_vector(s.image_y);
  return s;
}

void fsync_path(const std::string& path, int flags) {
  const int fd = ::open(path.c_str(), flags);
  if (fd < 0) return;
  (void)::fsync(fd);
  ::close(fd);
}

}  // namespace

std::vector<char> RealizationProgress::pack() const {
  io::ByteSink o;
  o.put<std::int32_t>(stage);
  o.put(time);
  o.put(amplitude);
  put_snapshot(o, spheres);
  o.put(plate_phase);
  o.put(seed);
  o.put(stream);
  o.put(phase);
  o.put<std::uint64_t>(observers.size());
  for (const auto& b : observers) o.put_bytes(b);
  o.put_vector(cursors);
  o.put(tally);
  o.put(wall_seconds);
  o.put(stops);
  o.put(frames_written);
  o.put_bytes(frame_log);
  o.put_vector(branch);
  return std::move(o.bytes());
}

RealizationProgress RealizationProgress::unpack(std::span<const char> bytes) {
  io::ByteSource in(bytes, "checkpoint: realization in progress");
  RealizationProgress p;
  p.stage = static_cast<Stage>(in.get<std::int32_t>());
  p.time = in.get<double>();
  p.amplitude = in.get<double>();
  p.spheres = get_snapshot(in);
  p.plate_phase = in.get<double>();
  p.seed = in.get<std::uint64_t>();
  p.stream = in.get<std::uint64_t>();
  p.phase = in.get<double>();
  const auto n = in.get<std::uint64_t>();
  for (std::uint64_t i = 0; i < n; ++i) {
    const auto b = in.get_bytes();
    p.observers.emplace_back(b.begin(), b.end());
  }
  in.get_vector(p.cursors);
  p.tally = in.get<Tally>();
  p.wall_seconds = in.get<double>();
  p.stops = in.get<std::uint64_t>();
  p.frames_written = in.get<std::uint64_t>();
  const auto f = in.get_bytes();
  p.frame_log.assign(f.begin(), f.end());
  in.get_vector(p.branch);
  return p;
}

std::vector<char> pack_frames(const std::vector<StoredFrame>& frames) {
  io::ByteSink o;
  o.put<std::uint64_t>(frames.size());
  for (const StoredFrame& f : frames) {
    put_snapshot(o, f.snapshot);
    o.put<std::uint64_t>(f.fields.size());
    for (const auto& [name, field] : f.fields) {
      o.put_string(name);
      o.put_string(field.first);
      o.put_vector(field.second);
    }
  }
  return std::move(o.bytes());
}

std::vector<StoredFrame> unpack_frames(std::span<const char> bytes) {
  std::vector<StoredFrame> frames;
  if (bytes.empty()) return frames;
  io::ByteSource in(bytes, "checkpoint: stored frames");
  const auto n = in.get<std::uint64_t>();
  for (std::uint64_t i = 0; i < n; ++i) {
    StoredFrame f;
    f.snapshot = get_snapshot(in);
    const auto m = in.get<std::uint64_t>();
    for (std::uint64_t j = 0; j < m; ++j) {
      std::string name = in.get_string();
      std::string unit = in.get_string();
      f.fields.push_back({std::move(name), {std::move(unit), in.get_vector<double>()}});
    }
    frames.push_back(std::move(f));
  }
  return frames;
}

std::string checkpoint_path(const Scene& scene) { return scene.output + ".ckpt"; }

void write_checkpoint(const std::string& path, const RunCheckpoint& c) {
  io::ByteSink o;
  for (char m : magic) o.put(m);
  o.put(format_version);
  o.put_string(c.scene_toml);
  o.put<std::int32_t>(c.first_realization);
  o.put<std::int32_t>(c.domains);
  o.put<std::int32_t>(c.tiles_x);
  o.put<std::int32_t>(c.tiles_y);
  o.put(c.queue);
  o.put(c.initial_temperature);
  o.put<std::uint8_t>(c.overwrite ? 1 : 0);
  o.put_bytes(c.finished);
  o.put_bytes(c.first_frames);
  o.put<std::uint64_t>(c.in_progress.size());
  for (const auto& [k, b] : c.in_progress) {
    o.put<std::int32_t>(k);
    o.put_bytes(b);
  }
  o.put(c.realizations_started);
  o.put(c.sessions);

  // Atomic: a checkpoint is either the previous one or the new one, whatever kills the
  // process (and whenever the machine goes down: fsync before the rename, and of the folder).
  const std::string tmp = path + ".tmp";
  std::FILE* f = std::fopen(tmp.c_str(), "wb");
  if (!f) throw std::runtime_error("checkpoint: cannot create '" + tmp + "'");
  const std::vector<char>& b = o.bytes();
  const bool ok = std::fwrite(b.data(), 1, b.size(), f) == b.size() && std::fflush(f) == 0 &&
                  ::fsync(::fileno(f)) == 0;
  if (std::fclose(f) != 0 || !ok) {
    std::remove(tmp.c_str());
    throw std::runtime_error("checkpoint: writing '" + tmp + "' failed (disk full?); the previous "
                             "checkpoint, if any, is intact");
  }
  if (std::rename(tmp.c_str(), path.c_str()) != 0) {
    std::remove(tmp.c_str());
    throw std::runtime_error("checkpoint: cannot rename '" + tmp + "' to '" + path + "'");
  }
  const std::filesystem::path dir = std::filesystem::path(path).parent_path();
  fsync_path(dir.empty() ? "." : dir.string(), O_RDONLY | O_DIRECTORY);
}

RunCheckpoint read_checkpoint(const std::string& path) {
  std::ifstream file(path, std::ios::binary);
  if (!file) throw std::runtime_error("checkpoint: cannot read '" + path + "'");
  std::stringstream ss;
  ss << file.rdbuf();
  const std::string bytes = ss.str();
  io::ByteSource in(std::span<const char>(bytes.data(), bytes.size()), "checkpoint '" + path + "'");
  for (char m : magic)
    if (bytes.size() < sizeof magic || in.get<char>() != m)
      throw std::runtime_error("'" + path + "' is not a shaker checkpoint");
  if (const auto v = in.get<std::uint32_t>(); v != format_version)
    throw std::runtime_error("checkpoint '" + path + "': format version " + std::to_string(v) +
                             ", this shaker reads version " + std::to_string(format_version));
  RunCheckpoint c;
  c.scene_toml = in.get_string();
  c.first_realization = in.get<std::int32_t>();
  c.domains = in.get<std::int32_t>();
  c.tiles_x = in.get<std::int32_t>();
  c.tiles_y = in.get<std::int32_t>();
  c.queue = in.get<std::int32_t>();
  c.initial_temperature = in.get<double>();
  c.overwrite = in.get<std::uint8_t>() != 0;
  auto bytes_of = [&] {
    const auto s = in.get_bytes();
    return std::vector<char>(s.begin(), s.end());
  };
  c.finished = bytes_of();
  c.first_frames = bytes_of();
  const auto n = in.get<std::uint64_t>();
  for (std::uint64_t i = 0; i < n; ++i) {
    const int k = in.get<std::int32_t>();
    c.in_progress[k] = bytes_of();
  }
  c.realizations_started = in.get<std::uint64_t>();
  c.sessions = in.get<std::uint64_t>();
  return c;
}

nlohmann::json resume_run(const std::string& path, RunOptions base) {
  auto c = std::make_shared<RunCheckpoint>(read_checkpoint(path));
  const Scene scene = parse_scene(c->scene_toml, path + ":scene");
  if (checkpoint_path(scene) != path && std::filesystem::exists(checkpoint_path(scene)) &&
      !std::filesystem::equivalent(checkpoint_path(scene), path))
    throw std::runtime_error("checkpoint '" + path + "' belongs to output '" + scene.output +
                             "', whose own checkpoint '" + checkpoint_path(scene) +
                             "' also exists: resume that one");
  base.first_realization = c->first_realization;
  base.domains = c->domains;
  base.tiles_x = c->tiles_x;
  base.tiles_y = c->tiles_y;
  base.queue = static_cast<QueueKind>(c->queue);
  base.initial_temperature = c->initial_temperature;
  base.overwrite = c->overwrite;
  base.resume = c;
  return run_scene(scene, base);
}

Checkpointer::Checkpointer(const Scene& scene, const RunOptions& options,
                           OrderedCombiner& combiner, const RunCheckpoint* restored)
    : combiner_(combiner) {
  // Rank 0 writes (it holds every finished realization); the checkpoint times, which shape
  // the dynamics, hold on every rank.
  enabled_ = scene.checkpoints() && ranks::root();
  every_ = scene.checkpoint_every;
  wall_ = scene.checkpoint_wall;
  path_ = checkpoint_path(scene);
  base_.scene_toml = scene_to_toml(scene);
  base_.first_realization = options.first_realization;
  base_.domains = options.domains;
  base_.tiles_x = options.tiles_x;
  base_.tiles_y = options.tiles_y;
  base_.queue = static_cast<std::int32_t>(options.queue);
  base_.initial_temperature = options.initial_temperature;
  base_.overwrite = options.overwrite;
  last_write_ = wall_now();
  if (restored) {
    restored_ = restored->in_progress;
    first_frames_ = restored->first_frames;
    started_ = restored->realizations_started;
    sessions_ = restored->sessions + 1;
    if (!restored->finished.empty()) {
      io::ByteSource in(restored->finished, "checkpoint: finished realizations");
      combiner_.restore(in);
    }
    // A realization submitted just before the last write may also have left its progress
    // there: finished wins. What is still in progress stays in the checkpoint until replaced.
    for (auto it = restored_.begin(); it != restored_.end();)
      it = combiner_.has(it->first) ? restored_.erase(it) : std::next(it);
    progress_ = restored_;
  }
}

std::optional<RealizationProgress> Checkpointer::take_restored(int k) {
  std::lock_guard<std::mutex> lock(mutex_);
  const auto it = restored_.find(k);
  if (it == restored_.end()) return std::nullopt;
  RealizationProgress p = RealizationProgress::unpack(it->second);
  restored_.erase(it);
  return p;
}

void Checkpointer::started() {
  std::lock_guard<std::mutex> lock(mutex_);
  ++started_;
}

std::uint64_t Checkpointer::realizations_started() const {
  std::lock_guard<std::mutex> lock(mutex_);
  return started_;
}

void Checkpointer::progress(int k, const RealizationProgress& p) {
  if (!ranks::root()) return;
  std::vector<char> bytes = p.pack();
  std::lock_guard<std::mutex> lock(mutex_);
  progress_[k] = std::move(bytes);
  if (enabled_ && (wall_ <= 0 || wall_now() - last_write_ >= wall_)) write_locked();
  // SHAKER_STOP_AFTER_CHECKPOINTS=n: this process sends itself SIGTERM at its n-th checkpoint
  // time (tests of the stop path at chosen points: tests/test_checkpoint.cpp).
  const char* e = std::getenv("SHAKER_STOP_AFTER_CHECKPOINTS");
  const long long stop_after = e ? std::atoll(e) : -1;
  if (++checkpoint_times_ == stop_after) std::raise(SIGTERM);
}

void Checkpointer::finished(int k, std::vector<char> frames) {
  std::lock_guard<std::mutex> lock(mutex_);
  progress_.erase(k);
  if (k == 0) first_frames_ = std::move(frames);
  if (enabled_ && (wall_ <= 0 || wall_now() - last_write_ >= wall_)) write_locked();
  // SHAKER_STOP_AFTER_REALIZATIONS=n: SIGTERM to this process when its n-th realization ends
  // (tests of a stop at a realization end).
  const char* e = std::getenv("SHAKER_STOP_AFTER_REALIZATIONS");
  if (e && ++realizations_ended_ == std::atoll(e)) std::raise(SIGTERM);
}

void Checkpointer::write() {
  std::lock_guard<std::mutex> lock(mutex_);
  write_locked();
}

void Checkpointer::rebuilt(double seconds) {
  std::lock_guard<std::mutex> lock(mutex_);
  ++rebuilds_;
  rebuild_seconds_ += seconds;
}

nlohmann::json Checkpointer::costs() const {
  std::lock_guard<std::mutex> lock(mutex_);
  return {{"writes", writes_},
          {"write_seconds", write_seconds_},
          {"bytes", bytes_},
          {"rebuilds", rebuilds_},
          {"rebuild_seconds", rebuild_seconds_}};
}

void Checkpointer::write_locked() {
  const double t0 = wall_now();
  RunCheckpoint c = base_;
  io::ByteSink finished;
  combiner_.save(finished);
  c.finished = std::move(finished.bytes());
  c.first_frames = first_frames_;
  c.in_progress = progress_;
  c.realizations_started = started_;
  c.sessions = sessions_;
  write_checkpoint(path_, c);
  last_write_ = wall_now();
  ++writes_;
  write_seconds_ += last_write_ - t0;
  std::error_code ec;
  bytes_ = std::filesystem::file_size(path_, ec);
}

}  // namespace shaker
