#pragma once
// mvmocap-sensor's streaming: the body tracker's results from a device or a recording, sent to
// the server as they come, until the limit, the end of the recording or a stop; a device lost on
// the way is waited for. At the end, the counts (and --report).
#include "options.hpp"

namespace mvmocap::sensor {

/// Streams as the options say; the exit code (kOk, or kRuntime when no datagram could be sent),
/// or a Failure with its own.
int stream(const Options& o);

}  // namespace mvmocap::sensor
