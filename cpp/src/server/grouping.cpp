#include "server/grouping.hpp"

#include <algorithm>
#include <cstdlib>
#include <limits>

namespace mvmocap::detail {
namespace {
// Open groups kept at most (a sensor flooding valid frames cannot grow the server without bound).
constexpr std::size_t kMaxOpenSlots = 1024;
}  // namespace

Grouper::Grouper(const ServerOptions& options, const SensorTable& sensors)
    : sensors_(sensors),
      sync_half_(static_cast<std::int64_t>(options.sync_window_ms * 500.0)),
      max_wait_(static_cast<std::int64_t>(options.max_wait_ms * 1000.0)),
      first_arrival_(std::numeric_limits<std::int64_t>::max()) {}

void Grouper::arrived(std::int64_t now) { first_arrival_ = std::min(first_arrival_, now); }

bool Grouper::late(std::int64_t capture) const { return emitted_any_ && capture <= last_emitted_ref_ + sync_half_; }

bool Grouper::place(int sensor, const Frame& frame, std::int64_t capture, std::int64_t now, std::vector<Slot>& ready) {
  auto it = slots_.end();
  std::int64_t best = sync_half_ + 1;
  for (auto sl = slots_.begin(); sl != slots_.end(); ++sl) {
    const std::int64_t d = std::llabs(sl->ref - capture);
    if (d < best && !sl->frames.count(sensor)) best = d, it = sl;
  }
  if (it == slots_.end()) {
    if (slots_.size() >= kMaxOpenSlots) {  // a flood of frames: the oldest group goes out as it is
      emit_through(0, ready);
      if (late(capture)) return false;
    }
    Slot sl;
    sl.ref = capture;
    sl.deadline = now + max_wait_;
    it = slots_.insert(std::upper_bound(slots_.begin(), slots_.end(), capture,
                                        [](std::int64_t c, const Slot& x) { return c < x.ref; }),
                       std::move(sl));
  }
  it->frames[sensor] = frame;
  it->last_arrival = now;
  if (complete(*it, now)) emit_through(it - slots_.begin(), ready);
  return true;
}

// Every live sensor has contributed. In the first max_wait after start-up no group is complete
// early: the sensors are still joining (their first frames would otherwise be late).
bool Grouper::complete(const Slot& slot, std::int64_t now) const {
  if (now - first_arrival_ < max_wait_) return false;
  for (const auto& [id, s] : sensors_)
    if (s.stats.live && !slot.frames.count(id)) return false;
  return true;
}

void Grouper::emit_through(std::ptrdiff_t index, std::vector<Slot>& ready) {
  for (std::ptrdiff_t i = 0; i <= index; ++i) {
    emitted_any_ = true;
    last_emitted_ref_ = std::max(last_emitted_ref_, slots_.front().ref);
    ready.push_back(std::move(slots_.front()));
    slots_.pop_front();
  }
}

void Grouper::due(std::int64_t now, std::vector<Slot>& ready) {
  std::ptrdiff_t last = -1;
  for (std::size_t i = 0; i < slots_.size(); ++i)
    if (slots_[i].deadline <= now || complete(slots_[i], now)) last = static_cast<std::ptrdiff_t>(i);
  if (last >= 0) emit_through(last, ready);
}

void Grouper::flush(std::vector<Slot>& ready) {
  if (!slots_.empty()) emit_through(static_cast<std::ptrdiff_t>(slots_.size()) - 1, ready);
}

std::int64_t Grouper::next_deadline() const {
  return slots_.empty() ? std::numeric_limits<std::int64_t>::max() : slots_.front().deadline;
}

}  // namespace mvmocap::detail
