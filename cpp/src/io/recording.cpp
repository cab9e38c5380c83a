#include "mvmocap/recording.hpp"

#include <fcntl.h>
#include <sys/stat.h>
#include <unistd.h>

#include <cerrno>
#include <cstdio>
#include <cstring>
#include <algorithm>
#include <fstream>
#include <iterator>

#include "mvmocap/error.hpp"

namespace mvmocap {
namespace {

// File: 16-byte header ("MVMCREC" NUL, u32 version 1, u32 zero), then records:
// u32 marker "RECD", u32 datagram size, i64 received_us, the datagram, u32 CRC-32 of the
// size, time and datagram.
constexpr char kFileMagic[8] = {'M', 'V', 'M', 'C', 'R', 'E', 'C', '\0'};
constexpr std::size_t kFileHeader = 16;
constexpr std::uint8_t kRecordMarker[4] = {'R', 'E', 'C', 'D'};
constexpr std::size_t kRecordOverhead = 4 + 4 + 8 + 4;

void put_le(std::vector<std::uint8_t>& out, std::uint64_t v, int bytes) {
  for (int i = 0; i < bytes; ++i) out.push_back(static_cast<std::uint8_t>(v >> (8 * i)));
}
std::uint64_t get_le(const std::uint8_t* p, int bytes) {
  std::uint64_t v = 0;
  for (int i = 0; i < bytes; ++i) v |= static_cast<std::uint64_t>(p[i]) << (8 * i);
  return v;
}

std::vector<std::uint8_t> file_header() {
  std::vector<std::uint8_t> h(kFileMagic, kFileMagic + 8);
  put_le(h, 1, 4);
  put_le(h, 0, 4);
  return h;
}

}  // namespace

RecordingWriter::RecordingWriter(const std::string& path) : path_(path) {
  std::FILE* existing = std::fopen(path.c_str(), "rb");
  bool fresh = true;
  if (existing) {
    std::uint8_t head[kFileHeader];
    const std::size_t got = std::fread(head, 1, kFileHeader, existing);
    std::fclose(existing);
    if (got > 0) {
      if (got < kFileHeader || std::memcmp(head, file_header().data(), kFileHeader) != 0)
        throw IoError("'" + path + "' exists and is not an mvmocap recording (refusing to append to it)");
      fresh = false;
      // A damaged tail (a crash mid-record) would hide everything appended after it: cut it off.
      const RecordingContents whole = read_recording(path);
      if (!whole.damage.empty() && ::truncate(path.c_str(), static_cast<off_t>(whole.valid_bytes)) != 0)
        throw IoError("cannot repair the damaged tail of recording '" + path + "': " + std::strerror(errno));
    }
  }
  fd_ = ::open(path.c_str(), O_WRONLY | O_CREAT | O_APPEND | O_CLOEXEC, 0644);
  if (fd_ < 0) throw IoError("cannot open recording '" + path + "' for appending: " + std::strerror(errno));
  struct stat st {};
  written_ = ::fstat(fd_, &st) == 0 ? static_cast<std::uint64_t>(st.st_size) : 0;
  if (fresh) {
    buffer_ = file_header();  // the file is new or empty
    try {
      flush();
    } catch (...) {
      ::close(fd_);
      fd_ = -1;
      throw;
    }
  }
}

RecordingWriter::~RecordingWriter() {
  try {
    close();
  } catch (...) {
  }
}

void RecordingWriter::append(const std::uint8_t* datagram, std::size_t size, std::int64_t received_us) {
  if (fd_ < 0) throw IoError("recording '" + path_ + "' is closed");
  const std::size_t start = buffer_.size();
  buffer_.insert(buffer_.end(), kRecordMarker, kRecordMarker + 4);
  put_le(buffer_, size, 4);
  put_le(buffer_, static_cast<std::uint64_t>(received_us), 8);
  buffer_.insert(buffer_.end(), datagram, datagram + size);
  put_le(buffer_, crc32(buffer_.data() + start + 4, buffer_.size() - start - 4), 4);
  if (buffer_.size() >= (1u << 20)) flush();
}

void RecordingWriter::flush() {
  if (fd_ < 0 || buffer_.empty()) return;
  std::size_t done = 0;
  while (done < buffer_.size()) {
    const ssize_t n = ::write(fd_, buffer_.data() + done, buffer_.size() - done);
    if (n < 0 && errno == EINTR) continue;
    if (n <= 0) {
      const int err = n < 0 ? errno : ENOSPC;
      const std::size_t lost = buffer_.size();
      buffer_.clear();
      // Cut a partly written record off, so that the file ends on a whole record.
      const bool cut = done == 0 || ::ftruncate(fd_, static_cast<off_t>(written_)) == 0;
      throw IoError("cannot write recording '" + path_ + "': " + std::strerror(err) + " (" + std::to_string(lost) +
                    " bytes not recorded; the file " +
                    (cut ? "keeps its " + std::to_string(written_) + " bytes of whole records)"
                         : "may end in a partial record, which readers skip)"));
    }
    done += static_cast<std::size_t>(n);
  }
  written_ += buffer_.size();
  buffer_.clear();
}

void RecordingWriter::close() {
  if (fd_ < 0) return;
  std::string error;
  try {
    flush();
  } catch (const IoError& e) {
    error = e.what();
  }
  const int fd = fd_;
  fd_ = -1;
  const bool synced = ::fsync(fd) == 0;
  const bool closed = ::close(fd) == 0;
  if (!error.empty()) throw IoError(error);
  if (!synced || !closed) throw IoError("cannot finish recording '" + path_ + "': " + std::strerror(errno));
}

RecordingContents read_recording(const std::string& path) {
  std::ifstream in(path, std::ios::binary);
  if (!in) throw IoError("cannot open recording '" + path + "'");
  const std::vector<std::uint8_t> data((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
  return parse_recording(data.data(), data.size(), "'" + path + "'");
}

RecordingContents parse_recording(const std::uint8_t* data, std::size_t file_size, const std::string& origin) {
  RecordingContents out;
  out.file_bytes = file_size;
  const auto header = file_header();
  if (file_size < kFileHeader) {
    if (!std::equal(data, data + file_size, header.begin())) throw IoError(origin + " is not an mvmocap recording");
    out.damage = "cut inside the file header";
    return out;
  }
  if (!std::equal(header.begin(), header.end(), data)) throw IoError(origin + " is not an mvmocap recording (bad header)");
  std::size_t pos = kFileHeader;
  out.valid_bytes = pos;
  while (pos < file_size) {
    const std::size_t left = file_size - pos;
    if (left < kRecordOverhead) {
      out.damage = "cut inside a record header at byte " + std::to_string(pos);
      break;
    }
    if (std::memcmp(&data[pos], kRecordMarker, 4) != 0) {
      out.damage = "no record marker at byte " + std::to_string(pos);
      break;
    }
    const std::size_t size = get_le(&data[pos + 4], 4);
    if (size > protocol::kMaxDatagram) {
      out.damage = "implausible record size at byte " + std::to_string(pos);
      break;
    }
    if (left < kRecordOverhead + size) {
      out.damage = "cut inside the record at byte " + std::to_string(pos);
      break;
    }
    const std::uint8_t* crc_at = &data[pos + 16 + size];
    if (get_le(crc_at, 4) != crc32(&data[pos + 4], 12 + size)) {
      out.damage = "checksum mismatch in the record at byte " + std::to_string(pos);
      break;
    }
    RecordedFrame r;
    r.received_us = static_cast<std::int64_t>(get_le(&data[pos + 8], 8));
    std::string reason;
    if (!decode_frame(&data[pos + 16], size, r.frame, reason)) {
      out.damage = "undecodable frame in the record at byte " + std::to_string(pos) + ": " + reason;
      break;
    }
    out.frames.push_back(std::move(r));
    pos += kRecordOverhead + size;
    out.valid_bytes = pos;
  }
  return out;
}

}  // namespace mvmocap
