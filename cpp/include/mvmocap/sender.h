/* mvmocap's embeddable sender: a sensor application's bodies to an mvmocap-server over UDP.
 *
 * C99, no dependency beyond the C library and the system's sockets (BSD sockets; Winsock 2 on
 * Windows, link ws2_32): its own CRC-32 and HMAC-SHA256, so that a Unity or Unreal plugin, a
 * Kinect for Windows SDK 2.0 program or an openFrameworks app can carry it. It writes the
 * protocol's version 1 datagram (docs/protocol.md); the library keeps each sender's sequence
 * counter. A sender is not thread-safe: one per thread, or a lock around it.
 *
 *     mvm_sender *s;
 *     if (mvm_sender_open(&s, "192.168.1.10", 9750, 1, NULL, 0) != MVM_OK) { ... mvm_strerror ... }
 *     ... per frame: mvm_sender_send(s, timestamp_us, bodies, 25, ids, positions, states, NULL);
 *     mvm_sender_close(s);
 *
 * Every function returns MVM_OK (0) or one of the error codes below; mvm_sender_error() says what
 * went wrong in words.
 */
#ifndef MVMOCAP_SENDER_H
#define MVMOCAP_SENDER_H

#include <stddef.h>
#include <stdint.h>

/* Windows: MVMOCAP_SENDER_BUILDING while building the DLL, MVMOCAP_SENDER_SHARED when using it
 * (mvmocap::sender sets it), neither for the static library. */
#if defined(_WIN32) && defined(MVMOCAP_SENDER_BUILDING)
#define MVM_API __declspec(dllexport)
#elif defined(_WIN32) && defined(MVMOCAP_SENDER_SHARED)
#define MVM_API __declspec(dllimport)
#elif defined(_WIN32)
#define MVM_API
#elif defined(__GNUC__)
#define MVM_API __attribute__((visibility("default")))
#else
#define MVM_API
#endif

#ifdef __cplusplus
extern "C" {
#endif

/* Error codes. */
#define MVM_OK 0
#define MVM_EINVAL 1   /* an argument is out of range: a NULL pointer, a count, a state, a coordinate... */
#define MVM_ETOOBIG 2  /* the datagram would pass the protocol's 8192 bytes: fewer bodies or joints */
#define MVM_EBUFFER 3  /* mvm_encode: the caller's buffer is smaller than the datagram */
#define MVM_EKEY 4     /* a key of 1 to 15 or more than 64 bytes (0: unsigned) */
#define MVM_ERESOLVE 5 /* the host name or address does not resolve to an IPv4 or IPv6 address */
#define MVM_ESOCKET 6  /* the socket could not be made (or, on Windows, Winsock started) */
#define MVM_ESEND 7    /* the system did not send the datagram (e.g. no route, a full buffer) */
#define MVM_ENOMEM 8   /* out of memory */
#define MVM_EFILE 9    /* mvm_read_key_file: the key file does not open or read */

/* The protocol's limits. */
#define MVM_MAX_BODIES 16
#define MVM_MAX_JOINTS 64
#define MVM_MAX_DATAGRAM 8192
#define MVM_MAX_KEY 64
#define MVM_FUSED_SENSOR_ID 65535 /* reserved for a server's fused frames: not a sensor's */

/* Tracking states, Kinect v2's TrackingState values. */
#define MVM_NOT_TRACKED 0
#define MVM_INFERRED 1
#define MVM_TRACKED 2

/* The datagram's size in bytes for these counts, with per-joint confidences or not, signed or not. */
MVM_API size_t mvm_datagram_size(uint32_t num_bodies, uint32_t num_joints, int with_confidence, int is_signed);

/* Encodes one frame into buf (capacity bytes), its size into *size. positions_m: num_bodies x
 * num_joints x 3 floats, metres, in the sensor's camera space; states: num_bodies x num_joints
 * (MVM_NOT_TRACKED, MVM_INFERRED, MVM_TRACKED; a NotTracked joint's coordinates are ignored);
 * body_ids: num_bodies tracking ids (NULL: 0, 1, 2, ...); confidence: NULL or num_bodies x
 * num_joints values >= 0; key: NULL and key_len 0 for an unsigned datagram, else 16 to 64 bytes
 * (HMAC-SHA256 tag). timestamp_us: microseconds of capture on the sender's own clock, within
 * +-2^60. For callers with a socket of their own; they keep the sequence. */
MVM_API int mvm_encode(uint8_t *buf, size_t capacity, size_t *size, uint16_t sensor_id, uint32_t sequence,
                       int64_t timestamp_us, uint32_t num_bodies, uint32_t num_joints, const uint64_t *body_ids,
                       const float *positions_m, const uint8_t *states, const float *confidence,
                       const uint8_t *key, size_t key_len);

/* Bytes a version-2 datagram has beyond the version-1 size mvm_datagram_size gives: its age at send. */
#define MVM_AGE_SIZE 4

/* mvm_encode, writing a version-2 datagram that also says age_us: the microseconds from the capture
 * (timestamp_us) to this send, measured on the sender's own clock (its pipeline latency). The
 * server then separates that latency from its clock offset. mvm_encode writes version 1, which has
 * no age: the server cannot tell its latency from its clock offset. */
MVM_API int mvm_encode_aged(uint8_t *buf, size_t capacity, size_t *size, uint16_t sensor_id, uint32_t sequence,
                            int64_t timestamp_us, uint32_t age_us, uint32_t num_bodies, uint32_t num_joints,
                            const uint64_t *body_ids, const float *positions_m, const uint8_t *states,
                            const float *confidence, const uint8_t *key, size_t key_len);

typedef struct mvm_sender mvm_sender;

/* Opens a sender of sensor_id (0..65534) to host:port (a name, an IPv4 or an IPv6 address); the
 * key as for mvm_encode (copied). On failure *out is NULL, except for MVM_ERESOLVE and
 * MVM_ESOCKET, where it is a closed sender whose mvm_sender_error() says why (close it too). */
MVM_API int mvm_sender_open(mvm_sender **out, const char *host, uint16_t port, uint16_t sensor_id,
                            const uint8_t *key, size_t key_len);

/* Encodes and sends one frame (arrays as for mvm_encode), with the next sequence number. The
 * sequence counts only frames sent. */
MVM_API int mvm_sender_send(mvm_sender *s, int64_t timestamp_us, uint32_t num_bodies, uint32_t num_joints,
                            const uint64_t *body_ids, const float *positions_m, const uint8_t *states,
                            const float *confidence);

/* mvm_sender_send with the frame's age at send (as for mvm_encode_aged): a version-2 datagram.
 * Take age_us from the clock the tracker's capture time is on, just before calling. */
MVM_API int mvm_sender_send_aged(mvm_sender *s, int64_t timestamp_us, uint32_t age_us, uint32_t num_bodies,
                                 uint32_t num_joints, const uint64_t *body_ids, const float *positions_m,
                                 const uint8_t *states, const float *confidence);

/* The last failure of this sender in words ("" when none); valid until its next call. */
MVM_API const char *mvm_sender_error(const mvm_sender *s);

/* The number of frames sent so far (the next sequence number). */
MVM_API uint32_t mvm_sender_sequence(const mvm_sender *s);

/* Closes the socket and frees the sender (NULL: nothing). Returns MVM_OK. */
MVM_API int mvm_sender_close(mvm_sender *s);

/* Sensor sensor_id's key from a key file (`mvmocap keys` writes one: a line "<sensor id> <key as 32
 * to 128 hex digits>" per sensor; blank lines and '#' comments ignored) into key[0, *key_len) (room
 * for MVM_MAX_KEY bytes), for mvm_sender_open. Every line is checked as the server checks it.
 * MVM_EFILE: the file does not open or read; MVM_EKEY: a bad line, or no key for the sensor;
 * MVM_EINVAL: a NULL argument. error: NULL, or error_size bytes for the reason (naming the line). */
MVM_API int mvm_read_key_file(const char *path, uint16_t sensor_id, uint8_t *key, size_t *key_len, char *error,
                              size_t error_size);

/* An error code in words. */
MVM_API const char *mvm_strerror(int code);

#ifdef __cplusplus
}
#endif

#endif /* MVMOCAP_SENDER_H */
