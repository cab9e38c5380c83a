#pragma once
// Authenticated datagrams (docs/protocol.md, "Authentication"): per-sensor shared keys and the
// HMAC-SHA256 tag a signed datagram carries. The implementation uses OpenSSL; this header does not.
#include <cstdint>
#include <map>
#include <memory>
#include <string>
#include <vector>

namespace mvmocap {

/// A shared secret for HMAC-SHA256, 16 to 64 bytes. Copies share the keyed state; every method
/// is const and safe to call from several threads at once.
class AuthKey {
 public:
  static constexpr std::size_t kMinSize = 16, kMaxSize = 64, kTagSize = 32;
  /// std::invalid_argument when the key is shorter than 16 or longer than 64 bytes.
  explicit AuthKey(const std::vector<std::uint8_t>& bytes);
  /// From hexadecimal text (32 to 128 digits); std::invalid_argument naming what is wrong.
  static AuthKey from_hex(const std::string& hex);
  /// A new random key of `size` bytes from the operating system's generator.
  static AuthKey generate(std::size_t size = 32);

  /// HMAC-SHA256 of data[0, size) into tag[0, 32).
  void tag(const std::uint8_t* data, std::size_t size, std::uint8_t* tag) const;
  /// Whether `tag` (32 bytes) is the tag of data[0, size), compared in constant time.
  bool verify(const std::uint8_t* data, std::size_t size, const std::uint8_t* tag) const;
  std::string hex() const;
  std::vector<std::uint8_t> bytes() const;
  std::size_t size() const;

 private:
  struct Impl;
  std::shared_ptr<const Impl> impl_;
};

/// A key file: one line per sensor, `<sensor id> <key as hex>`; blank lines and lines starting
/// with '#' are ignored. IoError naming the origin and line for a bad id, bad hex, a key of the
/// wrong size or a sensor listed twice.
std::map<int, AuthKey> parse_key_file(const std::string& text, const std::string& origin = "key file");
/// Reads and parses `path` (IoError if it cannot be read).
std::map<int, AuthKey> load_key_file(const std::string& path);
/// Writes a key file atomically, readable by its owner only (mode 0600).
void save_key_file(const std::string& path, const std::map<int, AuthKey>& keys);

}  // namespace mvmocap
