#pragma once
// Private: whole-file reads and atomic writes, with IoError messages that name the file.
#include <cstdio>
#include <fstream>
#include <sstream>
#include <string>

#include "mvmocap/error.hpp"

namespace mvmocap::detail {

/// `what` names the kind of file in messages ("body profile", "rig", ...).
inline std::string read_text_file(const std::string& path, const char* what) {
  std::ifstream in(path, std::ios::binary);
  if (!in) throw IoError(std::string("cannot open ") + what + " '" + path + "'");
  std::stringstream buffer;
  buffer << in.rdbuf();
  return buffer.str();
}

/// Writes a temporary file beside `path`, then renames it over `path`: never half-written.
inline void write_file_atomic(const std::string& path, const std::string& text, const char* what) {
  const std::string tmp = path + ".tmp";
  {
    std::ofstream out(tmp, std::ios::binary | std::ios::trunc);
    if (!out) throw IoError(std::string("cannot write ") + what + " '" + tmp + "'");
    out << text;
    out.flush();
    if (!out) throw IoError(std::string("cannot write ") + what + " '" + tmp + "' (disk full?)");
  }
  if (std::rename(tmp.c_str(), path.c_str()) != 0) {
    std::remove(tmp.c_str());
    throw IoError(std::string("cannot replace ") + what + " '" + path + "'");
  }
}

}  // namespace mvmocap::detail
