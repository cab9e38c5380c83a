#pragma once
// Recordings: an append-only file of datagrams (raw sensor frames and fused frames), each record
// self-delimiting and checksummed, so that a file cut at any byte reads back up to its last whole
// record (docs/protocol.md, "Recordings").
#include <cstdint>
#include <string>
#include <vector>

#include "mvmocap/protocol.hpp"

namespace mvmocap {

struct RecordedFrame {
  std::int64_t received_us = 0;  ///< when the recorder got it (its clock, microseconds)
  Frame frame;
};

struct RecordingContents {
  std::vector<RecordedFrame> frames;
  std::size_t valid_bytes = 0;  ///< the file is whole up to here
  std::size_t file_bytes = 0;
  std::string damage;           ///< empty when the file is whole; else what is wrong past valid_bytes
};

class RecordingWriter {
 public:
  /// Creates the file, or appends to an existing recording (IoError if it is not one). A damaged
  /// tail of an existing recording (cut mid-record) is truncated first, so that what is appended
  /// stays readable.
  explicit RecordingWriter(const std::string& path);
  ~RecordingWriter();
  RecordingWriter(const RecordingWriter&) = delete;
  RecordingWriter& operator=(const RecordingWriter&) = delete;

  /// Appends one datagram (already encoded) as one record (buffered; written by flush(), or
  /// when the buffer passes 1 MiB).
  void append(const std::uint8_t* datagram, std::size_t size, std::int64_t received_us);
  /// Writes the buffered records. When the disk is full (or any write fails) the file is cut
  /// back to its last whole record, the buffer is dropped and IoError says why: the file stays
  /// a readable recording.
  void flush();
  /// Flushes, syncs to disk and closes; the destructor does the same.
  void close();
  const std::string& path() const { return path_; }
  /// Bytes of whole records (and the header) in the file.
  std::uint64_t written_bytes() const { return written_; }

 private:
  std::string path_;
  int fd_ = -1;
  std::uint64_t written_ = 0;
  std::vector<std::uint8_t> buffer_;
};

/// Reads every whole record; a damaged or cut tail is reported in `damage`, never thrown.
/// IoError when the file cannot be opened or is not a recording at all.
RecordingContents read_recording(const std::string& path);
/// The same for a recording in memory; `origin` names it in errors.
RecordingContents parse_recording(const std::uint8_t* data, std::size_t size, const std::string& origin = "recording");

}  // namespace mvmocap
