#pragma once
// The server's settings as the command line, --config files and mm.Server give them: one table of
// options (names without the dashes, values as text) that also writes mvmocap-server --help.
#include <string>
#include <utility>
#include <vector>

#include "mvmocap/server_options.hpp"

namespace mvmocap {

/// One option of the server.
struct ServerOption {
  std::string name;           ///< the flag without its dashes, e.g. "sync-window" (Python: sync_window)
  std::string metavar;        ///< what its value is, e.g. "MS"; empty for a switch that takes none
  std::string help;           ///< one sentence or a few, without the default
  bool repeatable = false;    ///< may be given more than once (a list in a --config file)
  std::string default_value;  ///< as text, read from a default ServerSettings; empty: none
};

/// Every option in --help order. The command line's own --config, --version and --help are not in it.
const std::vector<ServerOption>& server_options();
/// The options part of mvmocap-server --help, generated from server_options().
std::string server_options_help();

struct ServerSettings {
  ServerOptions options;
  std::string rig, profile, keys, method = "state";  ///< file paths and the method's name

  /// One option, e.g. ("sync-window", "10"), ("spin", "true"). std::invalid_argument naming the
  /// option for an unknown one or a bad value.
  void apply(const std::string& key, const std::string& value);
  /// A --config file's text: a JSON object of options ("sync_window" or "sync-window"; only the
  /// repeatable ones may be lists). std::invalid_argument naming `origin` and the key.
  void apply_config(const std::string& json_text, const std::string& origin);
  /// Options in command-line order, as mvmocap-server and mm.Server take them: ("config", PATH)
  /// reads a --config file (IoError naming it), ("spin", "true") sets a switch, and a repeatable
  /// option given here replaces the list a config file gave it.
  void apply_arguments(const std::vector<std::pair<std::string, std::string>>& options);
  /// Reads the rig, profile and key files and checks the method: the options to start a Server
  /// with. IoError / std::invalid_argument naming the file or option.
  ServerOptions resolve() const;
};

}  // namespace mvmocap
