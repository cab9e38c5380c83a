/* The script both fake SDK libraries play (tests/fake_k4a/README.md): read from the file named by
 * $MVMOCAP_FAKE_K4A_SCRIPT, once per library. Test code, C99. */
#ifndef FAKE_K4A_SCRIPT_H
#define FAKE_K4A_SCRIPT_H

#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#define FAKE_JOINTS 32
#define FAKE_MAX_BODIES 16

typedef struct {
  uint32_t id;
  float xyz[FAKE_JOINTS][3]; /* mm, depth camera space */
  int confidence[FAKE_JOINTS];
} fake_body;

enum { FAKE_FRAME, FAKE_TIMEOUT, FAKE_UNPLUG, FAKE_READ_ERROR };

typedef struct {
  int kind;
  uint64_t ts_us;   /* FAKE_FRAME: the capture's device timestamp */
  int tries;        /* FAKE_UNPLUG: device look-ups that find nothing before it is back */
  int num_bodies;
  fake_body *bodies;
} fake_event;

typedef struct {
  int devices;
  char serial[8][32];
  int width, height;
  float fx, fy, cx, cy;
  int queue;           /* the tracker's queue: captures waiting beyond this are refused */
  double process_ms;   /* the tracker's time per capture */
  int fail_open, fail_calibration, fail_cameras, fail_tracker, fail_sync_jack;
  int sync_in, sync_out; /* a cable in the sync-in / sync-out jack (default: neither) */
  char config_log[1024]; /* k4a_device_start_cameras appends the configuration it was given here */
  int fail_pop_after;  /* >= 0: k4abt_tracker_pop_result fails once this many results are out (-1: never) */
  char depth_raw[1024]; /* width x height uint16 frames (mm), played in turn */
  int pace;            /* 1: captures come at their timestamps' pace */
  uint64_t epoch_ns;   /* with pace: CLOCK_MONOTONIC time of the first frame (0: when the cameras start),
                          so that fakes in several processes show a scripted moment at once */
  fake_event *events;
  int num_events;
} fake_script;

static void fake_die(const char *what) {
  fprintf(stderr, "fake k4a: %s\n", what);
  exit(70);
}

static fake_script *fake_script_get(void) {
  static fake_script *s = NULL;
  if (s) return s;
  s = (fake_script *)calloc(1, sizeof *s);
  s->devices = 1;
  strcpy(s->serial[0], "000000000001");
  s->width = 320, s->height = 288;
  s->fx = s->fy = 252.0f, s->cx = 160.0f, s->cy = 144.0f;
  s->queue = 3;
  s->pace = 1;
  s->fail_pop_after = -1;
  const char *path = getenv("MVMOCAP_FAKE_K4A_SCRIPT");
  if (!path) return s; /* one device, no frames */
  FILE *f = fopen(path, "r");
  if (!f) fake_die("the script does not open");
  static char line[1 << 16];
  int cap = 0;
  while (fgets(line, sizeof line, f)) {
    char *p = line;
    char word[32];
    int used = 0;
    if (sscanf(p, "%31s%n", word, &used) != 1 || word[0] == '#') continue;
    p += used;
    if (!strcmp(word, "devices")) {
      s->devices = 0;
      while (s->devices < 8 && sscanf(p, "%31s%n", s->serial[s->devices], &used) == 1) p += used, s->devices++;
    } else if (!strcmp(word, "depth_size")) {
      sscanf(p, "%d %d", &s->width, &s->height);
    } else if (!strcmp(word, "intrinsics")) {
      sscanf(p, "%f %f %f %f", &s->fx, &s->fy, &s->cx, &s->cy);
    } else if (!strcmp(word, "queue")) {
      sscanf(p, "%d", &s->queue);
    } else if (!strcmp(word, "process_ms")) {
      sscanf(p, "%lf", &s->process_ms);
    } else if (!strcmp(word, "pace")) {
      sscanf(p, "%d", &s->pace);
    } else if (!strcmp(word, "epoch_ns")) {
      unsigned long long t = 0;
      sscanf(p, "%llu", &t);
      s->epoch_ns = t;
    } else if (!strcmp(word, "fail")) {
      sscanf(p, "%31s%n", word, &used);
      if (!strcmp(word, "open")) s->fail_open = 1;
      else if (!strcmp(word, "calibration")) s->fail_calibration = 1;
      else if (!strcmp(word, "pop")) {
        if (sscanf(p + used, "%d", &s->fail_pop_after) != 1 || s->fail_pop_after < 0) fake_die("fail pop needs a count");
      }
      else if (!strcmp(word, "cameras")) s->fail_cameras = 1;
      else if (!strcmp(word, "tracker")) s->fail_tracker = 1;
      else if (!strcmp(word, "sync_jack")) s->fail_sync_jack = 1;
      else fake_die("unknown fail");
    } else if (!strcmp(word, "sync_jack")) {
      if (sscanf(p, "%d %d", &s->sync_in, &s->sync_out) != 2) fake_die("sync_jack needs IN OUT (0 or 1)");
    } else if (!strcmp(word, "config_log")) {
      sscanf(p, "%1023s", s->config_log);
    } else if (!strcmp(word, "depth_raw")) {
      sscanf(p, "%1023s", s->depth_raw);
    } else if (!strcmp(word, "frame") || !strcmp(word, "timeout") || !strcmp(word, "unplug") ||
               !strcmp(word, "read_error")) {
      if (s->num_events == cap) {
        cap = cap ? 2 * cap : 256;
        s->events = (fake_event *)realloc(s->events, cap * sizeof *s->events);
      }
      fake_event *e = &s->events[s->num_events++];
      memset(e, 0, sizeof *e);
      if (!strcmp(word, "frame")) {
        unsigned long long ts = 0;
        sscanf(p, "%llu", &ts);
        e->kind = FAKE_FRAME, e->ts_us = ts;
        e->bodies = (fake_body *)calloc(FAKE_MAX_BODIES, sizeof(fake_body));
      } else if (!strcmp(word, "timeout")) {
        e->kind = FAKE_TIMEOUT;
      } else if (!strcmp(word, "read_error")) {
        e->kind = FAKE_READ_ERROR;
      } else {
        e->kind = FAKE_UNPLUG;
        sscanf(p, "%d", &e->tries);
      }
    } else if (!strcmp(word, "body")) {
      /* body ID then x y z confidence for each of the 32 joints, of the frame above */
      if (!s->num_events || s->events[s->num_events - 1].kind != FAKE_FRAME) fake_die("a body outside a frame");
      fake_event *e = &s->events[s->num_events - 1];
      if (e->num_bodies == FAKE_MAX_BODIES) fake_die("too many bodies");
      fake_body *b = &e->bodies[e->num_bodies++];
      char *end;
      b->id = (uint32_t)strtoul(p, &end, 10);
      for (int j = 0; j < FAKE_JOINTS; j++) {
        for (int k = 0; k < 3; k++) b->xyz[j][k] = strtof(end, &end);
        b->confidence[j] = (int)strtol(end, &end, 10);
      }
    } else {
      fake_die("unknown line in the script");
    }
  }
  fclose(f);
  return s;
}

/* The frame event with this device timestamp (NULL if none). */
static inline const fake_event *fake_frame_at(const fake_script *s, uint64_t ts_us) {
  for (int i = 0; i < s->num_events; i++)
    if (s->events[i].kind == FAKE_FRAME && s->events[i].ts_us == ts_us) return &s->events[i];
  return NULL;
}

#endif
