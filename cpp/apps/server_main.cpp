// mvmocap-server: the native UDP fusion server. See --help and docs/server.md.
#include <mvmocap/error.hpp>
#include <mvmocap/server.hpp>
#include <mvmocap/server_config.hpp>
#include <mvmocap/version.hpp>

#include <atomic>
#include <sys/stat.h>

#include <csignal>
#include <cstdio>
#include <cstdlib>
#include <string>
#include <utility>
#include <vector>

namespace {

std::atomic<bool> g_stop{false};
extern "C" void on_signal(int) { g_stop.store(true); }

constexpr const char* kUsage = R"help(usage: mvmocap-server [options]

Receives skeleton frames from sensor PCs over UDP (docs/protocol.md), brings them into the
world frame with the rig, groups the frames captured together, associates the bodies across
sensors, fuses them and sends the fused frames (sensor id 65535) to every --output.

options:
)help";

constexpr const char* kEpilog = R"help(  --config FILE             a JSON object with any of these options (keys as above without
                            the dashes, e.g. {"method": "physical", "output": ["udp://..."]});
                            flags given after it override it
  --version                 print the version
  -h, --help                this help

example:
  mvmocap-server --rig rig.json --keys keys.txt --method physical --profile me.json \
                 --output udp://127.0.0.1:9760 --record session.rec --stats-interval 5

It prints "mvmocap-server: listening on HOST:PORT (...)" once ready, saying who may send.
SIGINT or SIGTERM stops it: pending frames are fused, the recording is flushed and closed,
the statistics printed.
)help";

bool takes_no_value(const std::string& key) {
  for (const auto& o : mvmocap::server_options())
    if (o.name == key) return o.metavar.empty();
  return false;
}

struct Usage : std::runtime_error {
  using std::runtime_error::runtime_error;
};

// Keys are secrets: say so when others may read the file.
void check_key_file_mode(const std::string& path) {
  struct stat st {};
  if (::stat(path.c_str(), &st) == 0 && (st.st_mode & 077))
    std::fprintf(stderr, "mvmocap-server: warning: key file '%s' is readable by others (chmod 600 it)\n", path.c_str());
}

}  // namespace

int main(int argc, char** argv) {
  mvmocap::ServerSettings s;
  try {
    std::vector<std::pair<std::string, std::string>> given;
    for (int i = 1; i < argc; ++i) {
      std::string arg = argv[i];
      if (arg == "-h" || arg == "--help") {
        std::fputs(kUsage, stdout);
        std::fputs(mvmocap::server_options_help().c_str(), stdout);
        std::fputs(kEpilog, stdout);
        return 0;
      }
      if (arg == "--version") {
        std::printf("mvmocap-server %s\n", mvmocap::kVersion);
        return 0;
      }
      if (arg.rfind("--", 0) != 0) throw Usage("unexpected argument '" + arg + "' (see --help)");
      std::string key = arg.substr(2), value;
      if (takes_no_value(key)) {  // a switch: --spin
        given.emplace_back(key, "true");
        continue;
      }
      const auto eq = key.find('=');
      if (eq != std::string::npos) {
        value = key.substr(eq + 1);
        key = key.substr(0, eq);
      } else {
        if (i + 1 >= argc) throw Usage("--" + key + " needs a value");
        value = argv[++i];
      }
      given.emplace_back(key, value);
    }
    try {
      s.apply_arguments(given);
    } catch (const std::invalid_argument& e) {
      throw Usage(e.what());
    } catch (const mvmocap::IoError& e) {
      throw Usage(e.what());
    }
    if (!s.keys.empty()) check_key_file_mode(s.keys);
    const mvmocap::ServerOptions options = s.resolve();
    std::signal(SIGXFSZ, SIG_IGN);  // a file size limit: the recording's write fails with a clear error instead

    mvmocap::Server server(options);
    struct sigaction sa {};
    sa.sa_handler = on_signal;
    sigemptyset(&sa.sa_mask);
    sa.sa_flags = 0;  // no SA_RESTART: poll() returns at once
    sigaction(SIGINT, &sa, nullptr);
    sigaction(SIGTERM, &sa, nullptr);
    std::signal(SIGPIPE, SIG_IGN);
    // One line, so that whoever waits for it also reads who may send.
    const std::string who = options.keys.empty()
                                ? "no --keys: datagrams are accepted from anyone who can reach it"
                                : "authentication on: signed datagrams of " + std::to_string(options.keys.size()) +
                                      " keyed sensors only";
    std::fprintf(stderr, "mvmocap-server: listening on %s (method %s%s%s%s; %s)\n", server.address().c_str(),
                 s.method.c_str(), options.rig ? ", rig " : "", s.rig.c_str(),
                 options.profile ? "" : ", learning the profile from the fused frames", who.c_str());
    std::fflush(stderr);
    server.run(g_stop);
    const mvmocap::ServerStats st = server.stats();
    if (options.stats_json) std::fprintf(stderr, "final %s\n", st.to_json().c_str());
    else std::fprintf(stderr, "mvmocap-server: stopped\n%s", st.to_text().c_str());
    return 0;
  } catch (const Usage& e) {
    std::fprintf(stderr, "mvmocap-server: %s\n", e.what());
    return 2;
  } catch (const std::exception& e) {
    std::fprintf(stderr, "mvmocap-server: %s\n", e.what());
    return 1;
  }
}
