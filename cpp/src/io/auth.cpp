#include "mvmocap/auth.hpp"

#include <openssl/core_names.h>
#include <openssl/crypto.h>
#include <openssl/evp.h>
#include <openssl/rand.h>

#include <cctype>
#include <set>
#include <sstream>
#include <stdexcept>

#include "file_io.hpp"
#include "mvmocap/error.hpp"

namespace mvmocap {

// A keyed HMAC-SHA256 context; tag() works on a copy, so the template is never modified.
struct AuthKey::Impl {
  std::vector<std::uint8_t> key;
  EVP_MAC* mac = nullptr;
  EVP_MAC_CTX* keyed = nullptr;
  ~Impl() {
    EVP_MAC_CTX_free(keyed);
    EVP_MAC_free(mac);
  }
};

AuthKey::AuthKey(const std::vector<std::uint8_t>& bytes) {
  if (bytes.size() < kMinSize || bytes.size() > kMaxSize)
    throw std::invalid_argument("key: " + std::to_string(bytes.size()) + " bytes, must be " + std::to_string(kMinSize) +
                                ".." + std::to_string(kMaxSize));
  auto impl = std::make_shared<Impl>();
  impl->key = bytes;
  impl->mac = EVP_MAC_fetch(nullptr, "HMAC", nullptr);
  if (impl->mac) impl->keyed = EVP_MAC_CTX_new(impl->mac);
  char digest[] = "SHA256";
  const OSSL_PARAM params[] = {OSSL_PARAM_construct_utf8_string(OSSL_MAC_PARAM_DIGEST, digest, 0), OSSL_PARAM_construct_end()};
  if (!impl->keyed || EVP_MAC_init(impl->keyed, impl->key.data(), impl->key.size(), params) != 1)
    throw std::runtime_error("OpenSSL: cannot set up HMAC-SHA256");
  impl_ = std::move(impl);
}

AuthKey AuthKey::from_hex(const std::string& hex) {
  if (hex.size() % 2 != 0) throw std::invalid_argument("key: an odd number of hex digits");
  std::vector<std::uint8_t> bytes;
  for (std::size_t i = 0; i < hex.size(); i += 2) {
    auto digit = [&](char c) -> int {
      if (c >= '0' && c <= '9') return c - '0';
      if (c >= 'a' && c <= 'f') return c - 'a' + 10;
      if (c >= 'A' && c <= 'F') return c - 'A' + 10;
      throw std::invalid_argument("key: '" + std::string(1, c) + "' is not a hex digit");
    };
    bytes.push_back(static_cast<std::uint8_t>(digit(hex[i]) * 16 + digit(hex[i + 1])));
  }
  return AuthKey(bytes);
}

AuthKey AuthKey::generate(std::size_t size) {
  std::vector<std::uint8_t> bytes(size);
  if (size < kMinSize || size > kMaxSize) return AuthKey(bytes);  // throws with the reason
  if (RAND_bytes(bytes.data(), static_cast<int>(size)) != 1) throw std::runtime_error("OpenSSL: no random bytes");
  return AuthKey(bytes);
}

void AuthKey::tag(const std::uint8_t* data, std::size_t size, std::uint8_t* out) const {
  EVP_MAC_CTX* ctx = EVP_MAC_CTX_dup(impl_->keyed);
  std::size_t written = 0;
  const bool ok = ctx && EVP_MAC_update(ctx, data, size) == 1 && EVP_MAC_final(ctx, out, &written, kTagSize) == 1 &&
                  written == kTagSize;
  EVP_MAC_CTX_free(ctx);
  if (!ok) throw std::runtime_error("OpenSSL: HMAC-SHA256 failed");
}

bool AuthKey::verify(const std::uint8_t* data, std::size_t size, const std::uint8_t* expected) const {
  std::uint8_t actual[kTagSize];
  tag(data, size, actual);
  return CRYPTO_memcmp(actual, expected, kTagSize) == 0;
}

std::string AuthKey::hex() const {
  static const char* digits = "0123456789abcdef";
  std::string out;
  for (std::uint8_t b : impl_->key) out += {digits[b >> 4], digits[b & 15]};
  return out;
}

std::vector<std::uint8_t> AuthKey::bytes() const { return impl_->key; }

std::size_t AuthKey::size() const { return impl_->key.size(); }

std::map<int, AuthKey> parse_key_file(const std::string& text, const std::string& origin) {
  std::map<int, AuthKey> keys;
  std::istringstream in(text);
  std::string line;
  for (int number = 1; std::getline(in, line); ++number) {
    const std::string where = origin + " line " + std::to_string(number) + ": ";
    std::istringstream words(line);
    std::string id_text, hex, extra;
    if (!(words >> id_text) || id_text[0] == '#') continue;
    if (!(words >> hex)) throw IoError(where + "expected '<sensor id> <key as hex>'");
    if (words >> extra && extra[0] != '#') throw IoError(where + "unexpected '" + extra + "' after the key");
    std::size_t used = 0;
    long id = -1;
    try {
      id = std::stol(id_text, &used);
    } catch (const std::exception&) {
      used = 0;
    }
    if (used != id_text.size() || id < 0 || id > 65534)
      throw IoError(where + "sensor id '" + id_text + "' is not an integer 0..65534");
    if (keys.count(static_cast<int>(id))) throw IoError(where + "sensor " + id_text + " has a key already");
    try {
      keys.emplace(static_cast<int>(id), AuthKey::from_hex(hex));
    } catch (const std::invalid_argument& e) {
      throw IoError(where + "sensor " + id_text + ": " + e.what() + " (a key is 32 to 128 hex digits)");
    }
  }
  return keys;
}

std::map<int, AuthKey> load_key_file(const std::string& path) {
  return parse_key_file(detail::read_text_file(path, "key file"), "key file '" + path + "'");
}

void save_key_file(const std::string& path, const std::map<int, AuthKey>& keys) {
  std::string text = "# mvmocap sensor keys: <sensor id> <HMAC-SHA256 key as hex>. Keep this file secret.\n";
  for (const auto& [id, key] : keys) text += std::to_string(id) + " " + key.hex() + "\n";
  detail::write_file_atomic(path, text, "key file", 0600);
}

}  // namespace mvmocap
