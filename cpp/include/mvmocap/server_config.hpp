#pragma once
// The server's settings as the command line and --config files give them (mvmocap-server --help):
// option names without the dashes, values as text; files named by them are read by resolve().
#include <string>

#include "mvmocap/server_options.hpp"

namespace mvmocap {

struct ServerSettings {
  ServerOptions options;
  std::string rig, profile, keys, method = "state";  ///< file paths and the method's name

  /// One option, e.g. ("sync-window", "10"). std::invalid_argument naming the option for an
  /// unknown one or a bad value.
  void apply(const std::string& key, const std::string& value);
  /// A --config file's text: a JSON object of options ("sync_window" or "sync-window"; only
  /// "output" may be a list). std::invalid_argument naming `origin` and the key.
  void apply_config(const std::string& json_text, const std::string& origin);
  /// Reads the rig, profile and key files and checks the method: the options to start a Server
  /// with. IoError / std::invalid_argument naming the file or option.
  ServerOptions resolve() const;
};

}  // namespace mvmocap
