/* An application with a tracker of its own sends its bodies to mvmocap-server with the embeddable
 * sender (mvmocap/sender.h): here one standing Kinect v2 body, 25 joints in JointType order, 2.5 m
 * in front of the sensor, stepping 1 cm to the side a frame, at 30 Hz.
 *
 *     send_body HOST PORT SENSOR_ID FRAMES [KEY_HEX]
 *
 * Builds on Linux (cc send_body.c -lmvmocap_sender) and Windows (link ws2_32 as well). */
#if !defined(_WIN32) && !defined(_POSIX_C_SOURCE)
#define _POSIX_C_SOURCE 200112L
#endif

#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "mvmocap/sender.h"

#ifdef _WIN32
#include <windows.h>
static long long now_us(void) {
  FILETIME t;
  GetSystemTimeAsFileTime(&t);
  return (long long)((((unsigned long long)t.dwHighDateTime << 32) | t.dwLowDateTime) / 10u);
}
static void pause_ms(int ms) { Sleep((DWORD)ms); }
#else
#include <time.h>
static long long now_us(void) {
  struct timespec t;
  clock_gettime(CLOCK_REALTIME, &t);
  return (long long)t.tv_sec * 1000000 + t.tv_nsec / 1000;
}
static void pause_ms(int ms) {
  struct timespec t;
  t.tv_sec = ms / 1000;
  t.tv_nsec = (long)(ms % 1000) * 1000000L;
  nanosleep(&t, NULL);
}
#endif

/* A standing body, metres, relative to its SpineBase, Kinect v2's 25 joints in order. */
static const float BODY[25][3] = {
    {0.0f, 0.0f, 0.0f},      {0.0f, 0.3f, 0.0f},     {0.0f, 0.62f, 0.0f},    {0.0f, 0.78f, 0.0f},
    {-0.18f, 0.5f, 0.0f},    {-0.229f, 0.224f, 0.0f}, {-0.272f, -0.022f, 0.0f}, {-0.284f, -0.091f, 0.0f},
    {0.18f, 0.5f, 0.0f},     {0.229f, 0.224f, 0.0f},  {0.272f, -0.022f, 0.0f}, {0.284f, -0.091f, 0.0f},
    {-0.09f, -0.05f, 0.0f},  {-0.09f, -0.48f, 0.0f},  {-0.09f, -0.88f, 0.0f},  {-0.09f, -0.93f, -0.1f},
    {0.09f, -0.05f, 0.0f},   {0.09f, -0.48f, 0.0f},   {0.09f, -0.88f, 0.0f},   {0.09f, -0.93f, -0.1f},
    {0.0f, 0.55f, 0.0f},     {-0.298f, -0.17f, 0.0f}, {-0.254f, -0.091f, -0.04f}, {0.298f, -0.17f, 0.0f},
    {0.254f, -0.091f, -0.04f}};

static int hex_key(const char *hex, unsigned char *key, size_t *len) {
  size_t n = strlen(hex), i;
  if (n % 2 != 0 || n / 2 > 64) return 0;
  for (i = 0; i < n / 2; ++i) {
    unsigned v;
    if (sscanf(hex + 2 * i, "%2x", &v) != 1) return 0;
    key[i] = (unsigned char)v;
  }
  *len = n / 2;
  return 1;
}

int main(int argc, char **argv) {
  mvm_sender *sender = NULL;
  unsigned char key[64];
  size_t key_len = 0;
  float positions[25][3];
  uint8_t states[25];
  uint64_t id = 72057594037927936ull;
  int frames, f, j, code;
  if (argc < 5 || argc > 6) {
    fprintf(stderr, "usage: send_body HOST PORT SENSOR_ID FRAMES [KEY_HEX]\n");
    return 2;
  }
  frames = atoi(argv[4]);
  if (argc == 6 && !hex_key(argv[5], key, &key_len)) {
    fprintf(stderr, "send_body: KEY_HEX: an even number of hex digits, at most 128\n");
    return 2;
  }
  code = mvm_sender_open(&sender, argv[1], (uint16_t)atoi(argv[2]), (uint16_t)atoi(argv[3]), key, key_len);
  if (code != MVM_OK) {
    fprintf(stderr, "send_body: %s: %s\n", mvm_strerror(code), sender ? mvm_sender_error(sender) : argv[1]);
    mvm_sender_close(sender);
    return 1;
  }
  for (f = 0; f < frames; ++f) {
    for (j = 0; j < 25; ++j) {
      positions[j][0] = BODY[j][0] + 0.01f * (float)f;
      positions[j][1] = BODY[j][1];
      positions[j][2] = BODY[j][2] + 2.5f;
      states[j] = MVM_TRACKED;
    }
    code = mvm_sender_send_aged(sender, now_us(), 0, 1, 25, &id, &positions[0][0], states, NULL); /* sent as captured */
    if (code != MVM_OK) {
      fprintf(stderr, "send_body: frame %d: %s: %s\n", f, mvm_strerror(code), mvm_sender_error(sender));
      mvm_sender_close(sender);
      return 1;
    }
    pause_ms(33);
  }
  printf("sent %u frames of sensor %s to %s:%s\n", (unsigned)mvm_sender_sequence(sender), argv[3], argv[1], argv[2]);
  mvm_sender_close(sender);
  return 0;
}
