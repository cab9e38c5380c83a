/* The embeddable sender (mvmocap/sender.h): the protocol's datagram, version 2 (version 1 from the
 * calls without an age), and a UDP socket. */
#if !defined(_WIN32) && !defined(_POSIX_C_SOURCE)
#define _POSIX_C_SOURCE 200112L /* getaddrinfo under -std=c99 */
#endif
#if defined(_WIN32) && !defined(_WIN32_WINNT)
#define _WIN32_WINNT 0x0600 /* getaddrinfo */
#endif

#include "mvmocap/sender.h"

#include <math.h>
#include <stdarg.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "digest.h"

#ifdef _WIN32
#include <winsock2.h>
#include <ws2tcpip.h>
typedef SOCKET mvm_socket;
#define MVM_NO_SOCKET INVALID_SOCKET
#else
#include <errno.h>
#include <netdb.h>
#include <sys/socket.h>
#include <sys/types.h>
#include <unistd.h>
typedef int mvm_socket;
#define MVM_NO_SOCKET (-1)
#endif

#define HEADER 24
#define TAG 32
#define CHECKSUM 4
#define MAX_KEY 64
#define MIN_KEY 16
#define MAX_COORDINATE_M 1000.0f
#define MAX_TIMESTAMP_US ((int64_t)1 << 60)

struct mvm_sender {
  mvm_socket socket;
  struct sockaddr_storage to;
  size_t to_len;
  uint16_t sensor_id;
  uint32_t sequence;
  uint8_t key[MAX_KEY];
  size_t key_len;
  int winsock; /* WSAStartup succeeded: WSACleanup at close */
  char error[256];
  uint8_t buffer[MVM_MAX_DATAGRAM];
};

static void say(char *why, size_t why_len, const char *format, ...) {
  va_list args;
  if (why == NULL || why_len == 0) return;
  va_start(args, format);
  vsnprintf(why, why_len, format, args);
  va_end(args);
}

static uint8_t *put16(uint8_t *p, uint16_t v) {
  p[0] = (uint8_t)v;
  p[1] = (uint8_t)(v >> 8);
  return p + 2;
}

static uint8_t *put32(uint8_t *p, uint32_t v) {
  p[0] = (uint8_t)v;
  p[1] = (uint8_t)(v >> 8);
  p[2] = (uint8_t)(v >> 16);
  p[3] = (uint8_t)(v >> 24);
  return p + 4;
}

static uint8_t *put64(uint8_t *p, uint64_t v) {
  put32(p, (uint32_t)v);
  return put32(p + 4, (uint32_t)(v >> 32));
}

static uint8_t *put_float(uint8_t *p, float f) {
  uint32_t bits;
  memcpy(&bits, &f, sizeof bits);
  return put32(p, bits);
}

size_t mvm_datagram_size(uint32_t num_bodies, uint32_t num_joints, int with_confidence, int is_signed) {
  size_t body = 8 + (size_t)num_joints * (with_confidence ? 17u : 13u);
  return HEADER + (size_t)num_bodies * body + (is_signed ? TAG : 0) + CHECKSUM;
}

static int check_key(const uint8_t *key, size_t key_len, char *why, size_t why_len) {
  if (key_len == 0) return MVM_OK;
  if (key == NULL) {
    say(why, why_len, "key: NULL with key_len %lu", (unsigned long)key_len);
    return MVM_EINVAL;
  }
  if (key_len < MIN_KEY || key_len > MAX_KEY) {
    say(why, why_len, "key: %lu bytes; a key has 16 to 64 (0: unsigned)", (unsigned long)key_len);
    return MVM_EKEY;
  }
  return MVM_OK;
}

/* mvm_encode, saying in `why` what is wrong. */
static int encode(uint8_t *buf, size_t capacity, size_t *size, uint16_t sensor_id, uint32_t sequence,
                  int64_t timestamp_us, int version, uint32_t age_us, uint32_t num_bodies, uint32_t num_joints, const uint64_t *body_ids,
                  const float *positions, const uint8_t *states, const float *confidence, const uint8_t *key,
                  size_t key_len, char *why, size_t why_len) {
  size_t need, b, j, n;
  uint8_t *p;
  int code;
  if (size == NULL || (buf == NULL && capacity > 0)) {
    say(why, why_len, "size: NULL, or buf NULL with a capacity");
    return MVM_EINVAL;
  }
  *size = 0;
  if (sensor_id == MVM_FUSED_SENSOR_ID) {
    say(why, why_len, "sensor id 65535 is reserved for a server's fused frames (0..65534)");
    return MVM_EINVAL;
  }
  if (num_bodies > MVM_MAX_BODIES) {
    say(why, why_len, "num_bodies: %lu, at most 16", (unsigned long)num_bodies);
    return MVM_EINVAL;
  }
  if (num_joints < 1 || num_joints > MVM_MAX_JOINTS) {
    say(why, why_len, "num_joints: %lu, 1 to 64 (25 for Kinect v2, 32 for Azure Kinect)", (unsigned long)num_joints);
    return MVM_EINVAL;
  }
  if (num_bodies > 0 && (positions == NULL || states == NULL)) {
    say(why, why_len, "positions_m and states: NULL with %lu bodies", (unsigned long)num_bodies);
    return MVM_EINVAL;
  }
  if (timestamp_us > MAX_TIMESTAMP_US || timestamp_us < -MAX_TIMESTAMP_US) {
    say(why, why_len, "timestamp_us: beyond +-2^60 microseconds");
    return MVM_EINVAL;
  }
  code = check_key(key, key_len, why, why_len);
  if (code != MVM_OK) return code;
  n = (size_t)num_bodies * num_joints;
  for (j = 0; j < n; ++j) {
    size_t body = j / num_joints, joint = j % num_joints;
    if (states[j] > MVM_TRACKED) {
      say(why, why_len, "states[%lu][%lu] is %u: not 0 (NotTracked), 1 (Inferred) or 2 (Tracked)",
          (unsigned long)body, (unsigned long)joint, (unsigned)states[j]);
      return MVM_EINVAL;
    }
    if (states[j] != MVM_NOT_TRACKED) {
      const float *x = positions + 3 * j;
      int axis;
      for (axis = 0; axis < 3; ++axis) {
        if (!(fabsf(x[axis]) <= MAX_COORDINATE_M)) { /* NaN fails too */
          say(why, why_len, "positions_m[%lu][%lu]: NaN, infinite or beyond 1000 m, and the joint is not NotTracked",
              (unsigned long)body, (unsigned long)joint);
          return MVM_EINVAL;
        }
      }
    }
    if (confidence != NULL && !(confidence[j] >= 0.0f && confidence[j] <= 3.4e38f)) {
      say(why, why_len, "confidence[%lu][%lu]: negative or not finite", (unsigned long)body, (unsigned long)joint);
      return MVM_EINVAL;
    }
  }
  need = mvm_datagram_size(num_bodies, num_joints, confidence != NULL, key_len > 0) +
         (version >= 2 ? MVM_AGE_SIZE : 0);
  if (need > MVM_MAX_DATAGRAM) {
    say(why, why_len, "%lu bodies of %lu joints take %lu bytes, past the protocol's 8192: send fewer",
        (unsigned long)num_bodies, (unsigned long)num_joints, (unsigned long)need);
    return MVM_ETOOBIG;
  }
  if (capacity < need) {
    say(why, why_len, "buf: %lu bytes, the datagram needs %lu", (unsigned long)capacity, (unsigned long)need);
    return MVM_EBUFFER;
  }
  p = buf;
  memcpy(p, "MVMC", 4);
  p += 4;
  *p++ = (uint8_t)version;
  *p++ = (uint8_t)((confidence != NULL ? 1u : 0u) | (key_len > 0 ? 2u : 0u));
  p = put16(p, sensor_id);
  p = put32(p, sequence);
  p = put64(p, (uint64_t)timestamp_us);
  *p++ = (uint8_t)num_bodies;
  *p++ = (uint8_t)num_joints;
  *p++ = 0;
  *p++ = 0;
  if (version >= 2) p = put32(p, age_us);
  for (b = 0; b < num_bodies; ++b) {
    const uint8_t *st = states + b * num_joints;
    const float *xyz = positions + 3 * b * num_joints;
    p = put64(p, body_ids != NULL ? body_ids[b] : (uint64_t)b);
    for (j = 0; j < num_joints; ++j) {
      int axis;
      for (axis = 0; axis < 3; ++axis) p = put_float(p, st[j] != MVM_NOT_TRACKED ? xyz[3 * j + axis] : 0.0f);
    }
    memcpy(p, st, num_joints);
    p += num_joints;
    if (confidence != NULL) {
      for (j = 0; j < num_joints; ++j) p = put_float(p, confidence[b * num_joints + j]);
    }
  }
  if (key_len > 0) {
    mvm_hmac_sha256(key, key_len, buf, (size_t)(p - buf), p);
    p += TAG;
  }
  p = put32(p, mvm_crc32(buf, (size_t)(p - buf)));
  *size = (size_t)(p - buf);
  return MVM_OK;
}

int mvm_encode(uint8_t *buf, size_t capacity, size_t *size, uint16_t sensor_id, uint32_t sequence,
               int64_t timestamp_us, uint32_t num_bodies, uint32_t num_joints, const uint64_t *body_ids,
               const float *positions_m, const uint8_t *states, const float *confidence, const uint8_t *key,
               size_t key_len) {
  return encode(buf, capacity, size, sensor_id, sequence, timestamp_us, 1, 0, num_bodies, num_joints, body_ids,
                positions_m, states, confidence, key, key_len, NULL, 0);
}

int mvm_encode_aged(uint8_t *buf, size_t capacity, size_t *size, uint16_t sensor_id, uint32_t sequence,
                    int64_t timestamp_us, uint32_t age_us, uint32_t num_bodies, uint32_t num_joints,
                    const uint64_t *body_ids, const float *positions_m, const uint8_t *states,
                    const float *confidence, const uint8_t *key, size_t key_len) {
  return encode(buf, capacity, size, sensor_id, sequence, timestamp_us, 2, age_us, num_bodies, num_joints, body_ids,
                positions_m, states, confidence, key, key_len, NULL, 0);
}

static void system_error(char *out, size_t len, const char *what) {
#ifdef _WIN32
  say(out, len, "%s: Winsock error %d", what, WSAGetLastError());
#else
  say(out, len, "%s: %s", what, strerror(errno));
#endif
}

int mvm_sender_open(mvm_sender **out, const char *host, uint16_t port, uint16_t sensor_id, const uint8_t *key,
                    size_t key_len) {
  mvm_sender *s;
  struct addrinfo hints, *found = NULL;
  char service[8];
  int code, rc;
  if (out == NULL) return MVM_EINVAL;
  *out = NULL;
  if (host == NULL || host[0] == '\0' || port == 0 || sensor_id == MVM_FUSED_SENSOR_ID) return MVM_EINVAL;
  code = check_key(key, key_len, NULL, 0);
  if (code != MVM_OK) return code;
  s = (mvm_sender *)calloc(1, sizeof *s);
  if (s == NULL) return MVM_ENOMEM;
  s->socket = MVM_NO_SOCKET;
  s->sensor_id = sensor_id;
  s->key_len = key_len;
  if (key_len > 0) memcpy(s->key, key, key_len);
#ifdef _WIN32
  {
    WSADATA data;
    if (WSAStartup(MAKEWORD(2, 2), &data) != 0) {
      say(s->error, sizeof s->error, "Winsock 2.2 could not be started");
      *out = s;
      return MVM_ESOCKET;
    }
    s->winsock = 1;
  }
#endif
  memset(&hints, 0, sizeof hints);
  hints.ai_family = AF_UNSPEC;
  hints.ai_socktype = SOCK_DGRAM;
  hints.ai_protocol = IPPROTO_UDP;
  snprintf(service, sizeof service, "%u", (unsigned)port);
  rc = getaddrinfo(host, service, &hints, &found);
  if (rc != 0 || found == NULL) {
#ifdef _WIN32
    say(s->error, sizeof s->error, "%s: does not resolve (Winsock error %d)", host, rc);
#else
    say(s->error, sizeof s->error, "%s: does not resolve (%s)", host, gai_strerror(rc));
#endif
    if (found != NULL) freeaddrinfo(found);
    *out = s;
    return MVM_ERESOLVE;
  }
  memcpy(&s->to, found->ai_addr, found->ai_addrlen);
  s->to_len = (size_t)found->ai_addrlen;
  s->socket = socket(found->ai_family, found->ai_socktype, found->ai_protocol);
  freeaddrinfo(found);
  if (s->socket == MVM_NO_SOCKET) {
    system_error(s->error, sizeof s->error, "socket");
    *out = s;
    return MVM_ESOCKET;
  }
  *out = s;
  return MVM_OK;
}

static int send_frame(mvm_sender *s, int64_t timestamp_us, int version, uint32_t age_us, uint32_t num_bodies,
                      uint32_t num_joints, const uint64_t *body_ids, const float *positions_m, const uint8_t *states,
                      const float *confidence) {
  size_t size;
  int code;
  if (s == NULL) return MVM_EINVAL;
  s->error[0] = '\0';
  if (s->socket == MVM_NO_SOCKET) {
    say(s->error, sizeof s->error, "the sender did not open");
    return MVM_ESOCKET;
  }
  code = encode(s->buffer, sizeof s->buffer, &size, s->sensor_id, s->sequence, timestamp_us, version, age_us,
                num_bodies, num_joints,
                body_ids, positions_m, states, confidence, s->key, s->key_len, s->error, sizeof s->error);
  if (code != MVM_OK) return code;
#ifdef _WIN32
  if (sendto(s->socket, (const char *)s->buffer, (int)size, 0, (const struct sockaddr *)&s->to, (int)s->to_len) !=
      (int)size) {
#else
  if (sendto(s->socket, s->buffer, size, 0, (const struct sockaddr *)&s->to, (socklen_t)s->to_len) != (ssize_t)size) {
#endif
    system_error(s->error, sizeof s->error, "sendto");
    return MVM_ESEND;
  }
  s->sequence++;
  return MVM_OK;
}

int mvm_sender_send(mvm_sender *s, int64_t timestamp_us, uint32_t num_bodies, uint32_t num_joints,
                    const uint64_t *body_ids, const float *positions_m, const uint8_t *states,
                    const float *confidence) {
  return send_frame(s, timestamp_us, 1, 0, num_bodies, num_joints, body_ids, positions_m, states, confidence);
}

int mvm_sender_send_aged(mvm_sender *s, int64_t timestamp_us, uint32_t age_us, uint32_t num_bodies,
                         uint32_t num_joints, const uint64_t *body_ids, const float *positions_m,
                         const uint8_t *states, const float *confidence) {
  return send_frame(s, timestamp_us, 2, age_us, num_bodies, num_joints, body_ids, positions_m, states, confidence);
}

const char *mvm_sender_error(const mvm_sender *s) { return s != NULL ? s->error : "no sender"; }

uint32_t mvm_sender_sequence(const mvm_sender *s) { return s != NULL ? s->sequence : 0; }

int mvm_sender_close(mvm_sender *s) {
  if (s == NULL) return MVM_OK;
  if (s->socket != MVM_NO_SOCKET) {
#ifdef _WIN32
    closesocket(s->socket);
#else
    close(s->socket);
#endif
  }
#ifdef _WIN32
  if (s->winsock) WSACleanup();
#endif
  memset(s->key, 0, sizeof s->key);
  free(s);
  return MVM_OK;
}

const char *mvm_strerror(int code) {
  switch (code) {
    case MVM_OK: return "ok";
    case MVM_EINVAL: return "an argument is out of range";
    case MVM_ETOOBIG: return "the datagram would pass the protocol's 8192 bytes";
    case MVM_EBUFFER: return "the buffer is smaller than the datagram";
    case MVM_EKEY: return "a key has 16 to 64 bytes (0: unsigned)";
    case MVM_ERESOLVE: return "the host does not resolve";
    case MVM_ESOCKET: return "the socket could not be made";
    case MVM_ESEND: return "the datagram was not sent";
    case MVM_ENOMEM: return "out of memory";
    case MVM_EFILE: return "the key file does not open or read";
    default: return "unknown error code";
  }
}
