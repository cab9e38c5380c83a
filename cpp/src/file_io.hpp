#pragma once
// Private: whole-file reads and atomic writes, with IoError messages that name the file.
#include <fcntl.h>
#include <sys/stat.h>
#include <unistd.h>

#include <cerrno>
#include <cstdio>
#include <cstring>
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

/// Writes a new temporary file beside `path` (created with `mode`) with what `fill(write)` writes
/// (`write(data, size)` appends; IoError on failure), syncs it and renames it over `path`, then
/// syncs the directory: a crash, a full disk or an exception at any moment leaves either the old
/// file or the new one, never a half-written one.
template <class Fill>
void write_file_atomic_with(const std::string& path, const char* what, mode_t mode, Fill&& fill) {
  std::string tmp = path + ".tmp-XXXXXX";
  const int fd = ::mkstemp(tmp.data());
  if (fd < 0) throw IoError(std::string("cannot write ") + what + " beside '" + path + "': " + std::strerror(errno));
  auto fail = [&](const char* step) {
    const int err = errno;
    ::close(fd);
    ::unlink(tmp.c_str());
    throw IoError(std::string("cannot ") + step + " " + what + " '" + path + "': " + std::strerror(err));
  };
  if (::fchmod(fd, mode) != 0) fail("write");
  bool failed = false;
  auto write = [&](const void* data, std::size_t size) {
    const char* bytes = static_cast<const char*>(data);
    for (std::size_t done = 0; done < size;) {
      const ssize_t n = ::write(fd, bytes + done, size - done);
      if (n < 0 && errno == EINTR) continue;
      if (n <= 0) {
        failed = true;
        fail("write");
      }
      done += static_cast<std::size_t>(n);
    }
  };
  try {
    fill(write);
  } catch (...) {
    if (!failed) {  // the filler's own error: the temporary file goes, the old file stays
      ::close(fd);
      ::unlink(tmp.c_str());
    }
    throw;
  }
  if (::fsync(fd) != 0) fail("write");
  if (::close(fd) != 0) {
    const int err = errno;
    ::unlink(tmp.c_str());
    throw IoError(std::string("cannot write ") + what + " '" + path + "': " + std::strerror(err));
  }
  if (std::rename(tmp.c_str(), path.c_str()) != 0) {
    const int err = errno;
    ::unlink(tmp.c_str());
    throw IoError(std::string("cannot replace ") + what + " '" + path + "': " + std::strerror(err));
  }
  const auto slash = path.rfind('/');
  const std::string dir = slash == std::string::npos ? "." : (slash == 0 ? "/" : path.substr(0, slash));
  const int dfd = ::open(dir.c_str(), O_RDONLY | O_DIRECTORY | O_CLOEXEC);
  if (dfd >= 0) {  // the rename itself survives a power cut
    ::fsync(dfd);
    ::close(dfd);
  }
}

inline void write_file_atomic(const std::string& path, const std::string& text, const char* what, mode_t mode = 0644) {
  write_file_atomic_with(path, what, mode, [&](auto& write) { write(text.data(), text.size()); });
}

}  // namespace mvmocap::detail
