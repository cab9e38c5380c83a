/* The embeddable sender's cost per frame: encode, encode + sign, and the whole send (encode, sign,
 * sendto) to a local UDP port, for B bodies of N joints (25 if not given; with per-joint confidence
 * if N is 32, as mvmocap-sensor sends them). Prints one line per case: its name and the median and
 * p99 of ROUNDS timings, each the mean of BATCH frames, in nanoseconds per frame.
 *     sender_bench PORT BODIES ROUNDS BATCH [JOINTS]          (bench/sensor.py builds and runs it) */
#define _POSIX_C_SOURCE 200112L
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <time.h>

#include "mvmocap/sender.h"

static double now_ns(void) {
  struct timespec t;
  clock_gettime(CLOCK_MONOTONIC, &t);
  return (double)t.tv_sec * 1e9 + (double)t.tv_nsec;
}

static int by_value(const void *a, const void *b) {
  double x = *(const double *)a, y = *(const double *)b;
  return (x > y) - (x < y);
}

static void report(const char *name, double *t, int rounds) {
  qsort(t, (size_t)rounds, sizeof *t, by_value);
  printf("%s %.1f %.1f\n", name, t[rounds / 2], t[(int)(0.99 * (rounds - 1))]);
}

int main(int argc, char **argv) {
  static float positions[16 * 32 * 3], confidence[16 * 32];
  static uint8_t states[16 * 32], buf[8192];
  uint8_t key[32];
  int port, bodies, rounds, batch, joints = 25, r, i, k;
  const float *c;
  double *t;
  mvm_sender *plain = NULL, *signed_ = NULL;
  size_t size;
  if (argc != 5 && argc != 6) {
    fprintf(stderr, "usage: sender_bench PORT BODIES ROUNDS BATCH [JOINTS]\n");
    return 2;
  }
  if (argc == 6) joints = atoi(argv[5]);
  if (joints != 25 && joints != 32) {
    fprintf(stderr, "sender_bench: JOINTS is 25 or 32\n");
    return 2;
  }
  port = atoi(argv[1]);
  bodies = atoi(argv[2]);
  rounds = atoi(argv[3]);
  batch = atoi(argv[4]);
  t = (double *)malloc(sizeof *t * (size_t)rounds);
  for (i = 0; i < 16 * 32 * 3; ++i) positions[i] = 0.001f * (float)i;
  for (i = 0; i < 16 * 32; ++i) confidence[i] = 2.0f / 3.0f;
  c = joints == 32 ? confidence : NULL;
  memset(states, MVM_TRACKED, sizeof states);
  memset(key, 7, sizeof key);
  if (mvm_sender_open(&plain, "127.0.0.1", (uint16_t)port, 1, NULL, 0) != MVM_OK ||
      mvm_sender_open(&signed_, "127.0.0.1", (uint16_t)port, 2, key, sizeof key) != MVM_OK) {
    fprintf(stderr, "sender_bench: cannot open the senders\n");
    return 1;
  }
  for (k = 0; k < 4; ++k) {
    for (r = 0; r < rounds; ++r) {
      double start = now_ns();
      for (i = 0; i < batch; ++i) {
        int code = MVM_OK;
        if (k == 0) code = mvm_encode(buf, sizeof buf, &size, 1, (uint32_t)i, i, (uint32_t)bodies, (uint32_t)joints, NULL,
                                      positions, states, c, NULL, 0);
        if (k == 1) code = mvm_encode(buf, sizeof buf, &size, 1, (uint32_t)i, i, (uint32_t)bodies, (uint32_t)joints, NULL,
                                      positions, states, c, key, sizeof key);
        if (k == 2) code = mvm_sender_send(plain, i, (uint32_t)bodies, (uint32_t)joints, NULL, positions, states, c);
        if (k == 3) code = mvm_sender_send(signed_, i, (uint32_t)bodies, (uint32_t)joints, NULL, positions, states, c);
        if (code != MVM_OK) {
          fprintf(stderr, "sender_bench: %s\n", mvm_strerror(code));
          return 1;
        }
      }
      t[r] = (now_ns() - start) / batch;
    }
    report(k == 0 ? "encode" : k == 1 ? "encode+sign" : k == 2 ? "send" : "send+sign", t, rounds);
  }
  mvm_sender_close(plain);
  mvm_sender_close(signed_);
  free(t);
  return 0;
}
