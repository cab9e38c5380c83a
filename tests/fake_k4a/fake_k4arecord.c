/* A fake libk4arecord.so.1.4 for the tests: the playback functions mvmocap-sensor calls, with the
 * documented signatures. A "recording" is any file that starts with the line `fake recording`; it
 * plays the script's frames as captures (a depth image of the script's size with the frame's device
 * timestamp, built through libk4a's own functions), fails a read at a `read_error` event and ends
 * after the last event. Its calibration is the fake device's. Test code, C99. */
#define _POSIX_C_SOURCE 200809L
#include "script.h"

#define API __attribute__((visibility("default")))

/* libk4a's, declared as documented (the calibration as an opaque block). */
extern int k4a_device_get_calibration(void *device, int depth_mode, int color_resolution, void *calibration);
extern int k4a_capture_create(void **capture);
extern int k4a_image_create(int format, int width, int height, int stride, void **image);
extern void k4a_image_set_device_timestamp_usec(void *image, uint64_t ts_us);
extern void k4a_capture_set_depth_image(void *capture, void *image);
extern void k4a_image_release(void *image);

typedef struct {
  int next_event;
} playback;

API int k4a_playback_open(const char *path, playback **out) {
  static const char magic[] = "fake recording";
  char head[sizeof magic] = {0};
  FILE *f = fopen(path, "rb");
  if (!f) return 1;
  const size_t got = fread(head, 1, sizeof magic - 1, f);
  fclose(f);
  if (got != sizeof magic - 1 || memcmp(head, magic, sizeof magic - 1) != 0) return 1;
  *out = (playback *)calloc(1, sizeof(playback));
  return 0;
}

API int k4a_playback_get_calibration(playback *p, void *calibration) {
  (void)p;
  if (fake_script_get()->fail_calibration) return 1;
  return k4a_device_get_calibration(NULL, 1, 0, calibration);
}

API int k4a_playback_get_next_capture(playback *p, void **out) {
  const fake_script *s = fake_script_get();
  while (p->next_event < s->num_events) {
    const fake_event *e = &s->events[p->next_event++];
    if (e->kind == FAKE_READ_ERROR) return 1; /* K4A_STREAM_RESULT_FAILED */
    if (e->kind != FAKE_FRAME) continue;
    void *capture = NULL, *depth = NULL;
    k4a_capture_create(&capture);
    k4a_image_create(4 /* DEPTH16 */, s->width, s->height, 2 * s->width, &depth);
    k4a_image_set_device_timestamp_usec(depth, e->ts_us);
    k4a_capture_set_depth_image(capture, depth);
    k4a_image_release(depth);
    *out = capture;
    return 0;
  }
  return 2; /* K4A_STREAM_RESULT_EOF */
}

API void k4a_playback_close(playback *p) { free(p); }
