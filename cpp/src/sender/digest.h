/* The sender's own checksums (private): CRC-32 and HMAC-SHA256. */
#ifndef MVMOCAP_SENDER_DIGEST_H
#define MVMOCAP_SENDER_DIGEST_H

#include <stddef.h>
#include <stdint.h>

#ifdef __cplusplus
extern "C" {
#endif

uint32_t mvm_crc32(const uint8_t *data, size_t size);
void mvm_sha256(const uint8_t *data, size_t size, uint8_t out[32]);
void mvm_hmac_sha256(const uint8_t *key, size_t key_len, const uint8_t *data, size_t size, uint8_t out[32]);

#ifdef __cplusplus
}
#endif

#endif
