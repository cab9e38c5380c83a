#pragma once
// The request to stop (SIGINT, SIGTERM), set by main's signal handler and read by every loop.
#include <atomic>

namespace mvmocap::sensor {

inline std::atomic<bool> g_stop{false};

}  // namespace mvmocap::sensor
