/* The embeddable sender's own digests against published test vectors, and its encoder's checks.
 * C, no test framework: a failed check prints its line and the test exits 1. */
#include <math.h>
#include <stdio.h>
#include <string.h>

#include "mvmocap/sender.h"
#include "sender/digest.h"

static int failures = 0;
#define CHECK(cond)                                                  \
  do {                                                               \
    if (!(cond)) {                                                   \
      fprintf(stderr, "%s:%d: failed: %s\n", __FILE__, __LINE__, #cond); \
      ++failures;                                                    \
    }                                                                \
  } while (0)

static void hex(const unsigned char *bytes, size_t n, char *out) {
  size_t i;
  for (i = 0; i < n; ++i) sprintf(out + 2 * i, "%02x", bytes[i]);
}

static void digests(void) {
  unsigned char out[32], key[131], data[152];
  char text[65];
  /* CRC-32's check value (zlib's crc32 of "123456789"). */
  CHECK(mvm_crc32((const uint8_t *)"123456789", 9) == 0xCBF43926u);
  CHECK(mvm_crc32(NULL, 0) == 0u);
  /* FIPS 180-2 examples. */
  mvm_sha256((const uint8_t *)"abc", 3, out);
  hex(out, 32, text);
  CHECK(strcmp(text, "ba7816bf8f01cfea414140de5dae2223b00361a396177a9cb410ff61f20015ad") == 0);
  mvm_sha256((const uint8_t *)"abcdbcdecdefdefgefghfghighijhijkijkljklmklmnlmnomnopnopq", 56, out);
  hex(out, 32, text);
  CHECK(strcmp(text, "248d6a61d20638b8e5c026930c3e6039a33ce45964ff2167f6ecedd419db06c1") == 0);
  /* RFC 4231, test cases 1, 2 and 6 (a key longer than the block). */
  memset(key, 0x0b, 20);
  mvm_hmac_sha256(key, 20, (const uint8_t *)"Hi There", 8, out);
  hex(out, 32, text);
  CHECK(strcmp(text, "b0344c61d8db38535ca8afceaf0bf12b881dc200c9833da726e9376c2e32cff7") == 0);
  mvm_hmac_sha256((const uint8_t *)"Jefe", 4, (const uint8_t *)"what do ya want for nothing?", 28, out);
  hex(out, 32, text);
  CHECK(strcmp(text, "5bdcc146bf60754e6a042426089575c75a003f089d2739839dec58b964ec3843") == 0);
  memset(key, 0xaa, 131);
  memcpy(data, "Test Using Larger Than Block-Size Key - Hash Key First", 54);
  mvm_hmac_sha256(key, 131, data, 54, out);
  hex(out, 32, text);
  CHECK(strcmp(text, "60e431591ee0b67f0d8a26aacbf5b77f8e0bc6213728c5140546040f0ee37f54") == 0);
}

static void encoder(void) {
  float positions[2 * 25 * 3];
  uint8_t states[2 * 25], buf[8192], key[32];
  float confidence[2 * 25];
  uint64_t ids[2] = {7, 9};
  size_t size = 0, i;
  for (i = 0; i < 2 * 25 * 3; ++i) positions[i] = 0.01f * (float)i;
  for (i = 0; i < 2 * 25; ++i) {
    states[i] = MVM_TRACKED;
    confidence[i] = 0.5f;
  }
  memset(key, 3, sizeof key);
  CHECK(mvm_datagram_size(1, 25, 0, 0) == 24 + 333 + 4);
  CHECK(mvm_datagram_size(6, 25, 1, 1) == 24 + 6 * 433 + 32 + 4);
  CHECK(mvm_encode(buf, sizeof buf, &size, 1, 5, 1000, 2, 25, ids, positions, states, NULL, NULL, 0) == MVM_OK);
  CHECK(size == mvm_datagram_size(2, 25, 0, 0) && memcmp(buf, "MVMC\x01\x00\x01\x00\x05", 9) == 0);
  CHECK(mvm_crc32(buf, size - 4) == (uint32_t)(buf[size - 4] | buf[size - 3] << 8 | buf[size - 2] << 16 |
                                               (uint32_t)buf[size - 1] << 24));
  CHECK(mvm_encode(buf, sizeof buf, &size, 1, 5, 1000, 2, 25, ids, positions, states, confidence, key, 32) == MVM_OK);
  CHECK(size == mvm_datagram_size(2, 25, 1, 1) && buf[5] == 3);
  /* Every error code of the encoder. */
  CHECK(mvm_encode(buf, 100, &size, 1, 0, 0, 2, 25, ids, positions, states, NULL, NULL, 0) == MVM_EBUFFER);
  CHECK(size == 0);
  CHECK(mvm_encode(buf, sizeof buf, &size, 65535, 0, 0, 1, 25, ids, positions, states, NULL, NULL, 0) == MVM_EINVAL);
  CHECK(mvm_encode(buf, sizeof buf, &size, 1, 0, 0, 17, 25, ids, positions, states, NULL, NULL, 0) == MVM_EINVAL);
  CHECK(mvm_encode(buf, sizeof buf, &size, 1, 0, 0, 1, 0, ids, positions, states, NULL, NULL, 0) == MVM_EINVAL);
  CHECK(mvm_encode(buf, sizeof buf, &size, 1, 0, 0, 1, 65, ids, positions, states, NULL, NULL, 0) == MVM_EINVAL);
  CHECK(mvm_encode(buf, sizeof buf, &size, 1, 0, 0, 1, 25, ids, NULL, states, NULL, NULL, 0) == MVM_EINVAL);
  CHECK(mvm_encode(buf, sizeof buf, &size, 1, 0, (int64_t)1 << 61, 1, 25, ids, positions, states, NULL, NULL, 0) ==
        MVM_EINVAL);
  CHECK(mvm_encode(buf, sizeof buf, &size, 1, 0, 0, 1, 25, ids, positions, states, NULL, key, 8) == MVM_EKEY);
  CHECK(mvm_encode(buf, sizeof buf, &size, 1, 0, 0, 1, 25, ids, positions, states, NULL, NULL, 32) == MVM_EINVAL);
  CHECK(mvm_encode(NULL, 0, NULL, 1, 0, 0, 1, 25, ids, positions, states, NULL, NULL, 0) == MVM_EINVAL);
  states[3] = 3;
  CHECK(mvm_encode(buf, sizeof buf, &size, 1, 0, 0, 1, 25, ids, positions, states, NULL, NULL, 0) == MVM_EINVAL);
  states[3] = MVM_TRACKED;
  positions[4] = NAN;
  CHECK(mvm_encode(buf, sizeof buf, &size, 1, 0, 0, 1, 25, ids, positions, states, NULL, NULL, 0) == MVM_EINVAL);
  states[1] = MVM_NOT_TRACKED; /* a NotTracked joint's coordinates are ignored */
  CHECK(mvm_encode(buf, sizeof buf, &size, 1, 0, 0, 1, 25, ids, positions, states, NULL, NULL, 0) == MVM_OK);
  positions[4] = 1.0f;
  positions[7] = 1001.0f;
  CHECK(mvm_encode(buf, sizeof buf, &size, 1, 0, 0, 1, 25, ids, positions, states, NULL, NULL, 0) == MVM_EINVAL);
  positions[7] = 1.0f;
  confidence[0] = -1.0f;
  CHECK(mvm_encode(buf, sizeof buf, &size, 1, 0, 0, 1, 25, ids, positions, states, confidence, NULL, 0) == MVM_EINVAL);
  {
    static float big[16 * 64 * 3];
    static uint8_t tracked[16 * 64];
    static float conf[16 * 64];
    memset(tracked, MVM_TRACKED, sizeof tracked);
    CHECK(mvm_encode(buf, sizeof buf, &size, 1, 0, 0, 16, 64, NULL, big, tracked, conf, NULL, 0) == MVM_ETOOBIG);
  }
  CHECK(strcmp(mvm_strerror(MVM_ETOOBIG), "the datagram would pass the protocol's 8192 bytes") == 0);
}

static void sender(void) {
  mvm_sender *s = NULL;
  float positions[25 * 3] = {0};
  uint8_t states[25];
  memset(states, MVM_TRACKED, sizeof states);
  CHECK(mvm_sender_open(NULL, "127.0.0.1", 9, 1, NULL, 0) == MVM_EINVAL);
  CHECK(mvm_sender_open(&s, "127.0.0.1", 9, 65535, NULL, 0) == MVM_EINVAL && s == NULL);
  CHECK(mvm_sender_open(&s, "", 9, 1, NULL, 0) == MVM_EINVAL && s == NULL);
  CHECK(mvm_sender_open(&s, "no-such-host.invalid", 9, 1, NULL, 0) == MVM_ERESOLVE);
  CHECK(s != NULL && strstr(mvm_sender_error(s), "does not resolve") != NULL);
  CHECK(mvm_sender_send(s, 0, 1, 25, NULL, positions, states, NULL) == MVM_ESOCKET);
  mvm_sender_close(s);
  /* UDP to the discard port: sent (nobody need listen), the sequence counting. */
  CHECK(mvm_sender_open(&s, "127.0.0.1", 9, 1, NULL, 0) == MVM_OK);
  CHECK(mvm_sender_send(s, 10, 1, 25, NULL, positions, states, NULL) == MVM_OK);
  CHECK(mvm_sender_send(s, 20, 1, 25, NULL, positions, states, NULL) == MVM_OK && mvm_sender_sequence(s) == 2);
  states[0] = 9;
  CHECK(mvm_sender_send(s, 30, 1, 25, NULL, positions, states, NULL) == MVM_EINVAL);
  CHECK(strstr(mvm_sender_error(s), "states[0][0] is 9") != NULL && mvm_sender_sequence(s) == 2);
  CHECK(mvm_sender_close(s) == MVM_OK && mvm_sender_close(NULL) == MVM_OK);
}

int main(void) {
  digests();
  encoder();
  sender();
  if (failures) {
    fprintf(stderr, "%d checks failed\n", failures);
    return 1;
  }
  printf("sender: every check passed\n");
  return 0;
}
