/* A fake libk4a.so.1.4 for the tests: the functions mvmocap-sensor calls, with the documented
 * signatures, playing the script of script.h (devices, depth images, capture timeouts, a device
 * unplugged). Built by the tests (tests/python/fake_k4a.py); no relation to Microsoft's code. */
#define _POSIX_C_SOURCE 200809L
#include "script.h"

#include <math.h>
#include <pthread.h>
#include <stdbool.h>
#include <time.h>

#define API __attribute__((visibility("default")))

typedef struct {
  float rotation[9], translation[3];
} extrinsics_t;
typedef struct {
  int type;
  unsigned int parameter_count;
  float parameters[15];
} intrinsics_t;
typedef struct {
  extrinsics_t extrinsics;
  intrinsics_t intrinsics;
  int resolution_width, resolution_height;
  float metric_radius;
} camera_t;
typedef struct {
  camera_t depth, color;
  extrinsics_t extrinsics[4][4];
  int depth_mode, color_resolution;
} calibration_t;
typedef struct {
  int color_format, color_resolution, depth_mode, camera_fps;
  bool synchronized_images_only;
  int32_t depth_delay_off_color_usec;
  int wired_sync_mode;
  uint32_t subordinate_delay_off_master_usec;
  bool disable_streaming_indicator;
} configuration_t;

typedef struct image {
  int refs, width, height, stride, format;
  uint64_t device_us, system_ns;
  uint8_t *buffer;
} image;
typedef struct capture {
  int refs;
  image *depth;
} capture;
typedef struct device {
  int index, started, lost;
  int depth_mode;
} device;

static pthread_mutex_t lock = PTHREAD_MUTEX_INITIALIZER;
static int next_event = 0, lost_tries = 0, depth_frame = 0;
static uint64_t paced_from_ns;
static uint64_t paced_first_us;

static uint64_t now_ns(void) {
  struct timespec t;
  clock_gettime(CLOCK_MONOTONIC, &t);
  return (uint64_t)t.tv_sec * 1000000000ull + (uint64_t)t.tv_nsec;
}

static void sleep_ms(double ms) {
  struct timespec t = {(time_t)(ms / 1000), (long)(fmod(ms, 1000.0) * 1e6)};
  nanosleep(&t, NULL);
}

API uint32_t k4a_device_get_installed_count(void) {
  fake_script *s = fake_script_get();
  pthread_mutex_lock(&lock);
  int n = s->devices;
  if (lost_tries > 0) lost_tries--, n = 0;
  pthread_mutex_unlock(&lock);
  return (uint32_t)n;
}

API int k4a_device_open(uint32_t index, device **out) {
  fake_script *s = fake_script_get();
  if (s->fail_open || (int)index >= s->devices || lost_tries > 0) return 1;
  device *d = (device *)calloc(1, sizeof *d);
  d->index = (int)index;
  *out = d;
  return 0;
}

API void k4a_device_close(device *d) { free(d); }

API int k4a_device_get_serialnum(device *d, char *out, size_t *size) {
  const char *serial = fake_script_get()->serial[d->index];
  size_t need = strlen(serial) + 1;
  if (!out || *size < need) {
    *size = need;
    return 2;
  }
  memcpy(out, serial, need);
  *size = need;
  return 0;
}

API int k4a_device_get_calibration(device *d, int depth_mode, int color_resolution, calibration_t *c) {
  (void)d;
  fake_script *s = fake_script_get();
  if (s->fail_calibration) return 1;
  memset(c, 0, sizeof *c);
  c->depth.intrinsics.type = 4; /* Brown-Conrady, no distortion */
  c->depth.intrinsics.parameter_count = 14;
  c->depth.intrinsics.parameters[0] = s->cx;
  c->depth.intrinsics.parameters[1] = s->cy;
  c->depth.intrinsics.parameters[2] = s->fx;
  c->depth.intrinsics.parameters[3] = s->fy;
  c->depth.resolution_width = s->width;
  c->depth.resolution_height = s->height;
  c->depth.extrinsics.rotation[0] = c->depth.extrinsics.rotation[4] = c->depth.extrinsics.rotation[8] = 1.0f;
  c->depth_mode = depth_mode;
  c->color_resolution = color_resolution;
  return 0;
}

/* Whether the SDK would take this configuration: the wired-sync rules of its documentation (a
 * subordinate needs a cable in sync-in, a master one in sync-out and its colour camera on; only a
 * subordinate is delayed, by one frame period at most) and synchronized_images_only's. */
static int config_refused(const fake_script *s, const configuration_t *c) {
  static const uint32_t period_us[3] = {1000000 / 5, 1000000 / 15, 1000000 / 30};
  if (s->fail_cameras || c->depth_mode == 0) return 1;
  if (c->camera_fps < 0 || c->camera_fps > 2 || c->wired_sync_mode < 0 || c->wired_sync_mode > 2) return 1;
  if (c->wired_sync_mode == 2 && !s->sync_in) return 1;
  if (c->wired_sync_mode == 1 && (!s->sync_out || c->color_resolution == 0)) return 1;
  if (c->wired_sync_mode == 2 && c->subordinate_delay_off_master_usec > period_us[c->camera_fps]) return 1;
  if (c->wired_sync_mode != 2 && c->subordinate_delay_off_master_usec != 0) return 1;
  if (c->synchronized_images_only && c->color_resolution == 0) return 1;
  return 0;
}

API int k4a_device_get_sync_jack(device *d, bool *sync_in, bool *sync_out) {
  (void)d;
  fake_script *s = fake_script_get();
  if (s->fail_sync_jack) return 1;
  *sync_in = s->sync_in != 0;
  *sync_out = s->sync_out != 0;
  return 0;
}

API int k4a_device_start_cameras(device *d, const configuration_t *config) {
  fake_script *s = fake_script_get();
  const int refused = config_refused(s, config);
  if (s->config_log[0]) {
    FILE *f = fopen(s->config_log, "a");
    if (!f) fake_die("config_log does not open");
    fprintf(f,
            "color_format %d color_resolution %d depth_mode %d camera_fps %d synchronized_images_only %d "
            "depth_delay_off_color_usec %d wired_sync_mode %d subordinate_delay_off_master_usec %u "
            "disable_streaming_indicator %d result %d\n",
            config->color_format, config->color_resolution, config->depth_mode, config->camera_fps,
            (int)config->synchronized_images_only, (int)config->depth_delay_off_color_usec, config->wired_sync_mode,
            (unsigned)config->subordinate_delay_off_master_usec, (int)config->disable_streaming_indicator, refused);
    fclose(f);
  }
  if (refused) return 1;
  d->started = 1;
  d->depth_mode = config->depth_mode;
  pthread_mutex_lock(&lock);
  /* The first frame still to come is due now, or at the script's epoch (its very first frame). */
  paced_from_ns = s->epoch_ns ? s->epoch_ns : now_ns();
  paced_first_us = 0;
  for (int i = s->epoch_ns ? 0 : next_event; i < s->num_events; i++)
    if (s->events[i].kind == FAKE_FRAME) {
      paced_first_us = s->events[i].ts_us;
      break;
    }
  pthread_mutex_unlock(&lock);
  return 0;
}

API void k4a_device_stop_cameras(device *d) { d->started = 0; }

static image *new_depth(fake_script *s, uint64_t ts_us, uint64_t system_ns) {
  image *im = (image *)calloc(1, sizeof *im);
  im->refs = 1, im->width = s->width, im->height = s->height, im->stride = 2 * s->width, im->format = 4;
  im->device_us = ts_us, im->system_ns = system_ns;
  size_t bytes = (size_t)im->stride * (size_t)im->height;
  im->buffer = (uint8_t *)calloc(1, bytes);
  if (s->depth_raw[0]) {
    FILE *f = fopen(s->depth_raw, "rb");
    if (!f) fake_die("depth_raw does not open");
    fseek(f, 0, SEEK_END);
    long frames = ftell(f) / (long)bytes;
    if (frames < 1) fake_die("depth_raw is smaller than one frame");
    fseek(f, (long)((depth_frame++ % frames) * (long)bytes), SEEK_SET);
    if (fread(im->buffer, 1, bytes, f) != bytes) fake_die("depth_raw does not read");
    fclose(f);
  }
  return im;
}

API int k4a_device_get_capture(device *d, capture **out, int32_t timeout_ms) {
  fake_script *s = fake_script_get();
  if (!d->started) return 1;
  if (d->lost) return 1;
  pthread_mutex_lock(&lock);
  if (next_event >= s->num_events) {
    pthread_mutex_unlock(&lock);
    sleep_ms(timeout_ms < 0 || timeout_ms > 50 ? 50 : timeout_ms);
    return 2;
  }
  fake_event *e = &s->events[next_event++];
  if (e->kind == FAKE_TIMEOUT || e->kind == FAKE_READ_ERROR) { /* a read error is a recording's: here a timeout */
    pthread_mutex_unlock(&lock);
    sleep_ms(5);
    return 2;
  }
  if (e->kind == FAKE_UNPLUG) {
    lost_tries = e->tries;
    d->lost = 1;
    pthread_mutex_unlock(&lock);
    return 1;
  }
  uint64_t due = now_ns();
  if (s->pace && e->ts_us >= paced_first_us) {
    const uint64_t at = paced_from_ns + (e->ts_us - paced_first_us) * 1000ull;
    if (at > due) sleep_ms((double)(at - due) / 1e6);
    due = at; /* the moment of the capture */
  }
  pthread_mutex_unlock(&lock);
  capture *c = (capture *)calloc(1, sizeof *c);
  c->refs = 1;
  c->depth = new_depth(s, e->ts_us, due);
  *out = c;
  return 0;
}

/* What a recording library builds its captures with (fake_k4arecord.c), as documented. */
API int k4a_capture_create(capture **out) {
  capture *c = (capture *)calloc(1, sizeof *c);
  c->refs = 1;
  *out = c;
  return 0;
}

API int k4a_image_create(int format, int width, int height, int stride, image **out) {
  image *im = (image *)calloc(1, sizeof *im);
  im->refs = 1, im->width = width, im->height = height, im->stride = stride, im->format = format;
  im->buffer = (uint8_t *)calloc(1, (size_t)stride * (size_t)height);
  *out = im;
  return 0;
}

API void k4a_image_set_device_timestamp_usec(image *im, uint64_t ts_us) { im->device_us = ts_us; }

API void k4a_image_reference(image *im) { __atomic_add_fetch(&im->refs, 1, __ATOMIC_SEQ_CST); }

API void k4a_image_release(image *im) {
  if (im && __atomic_sub_fetch(&im->refs, 1, __ATOMIC_SEQ_CST) == 0) {
    free(im->buffer);
    free(im);
  }
}

API image *k4a_capture_get_depth_image(capture *c) {
  if (!c->depth) return NULL;
  k4a_image_reference(c->depth);
  return c->depth;
}

API void k4a_capture_set_depth_image(capture *c, image *im) {
  k4a_image_reference(im);
  k4a_image_release(c->depth);
  c->depth = im;
}

API void k4a_capture_reference(capture *c) { __atomic_add_fetch(&c->refs, 1, __ATOMIC_SEQ_CST); }

API void k4a_capture_release(capture *c) {
  if (c && __atomic_sub_fetch(&c->refs, 1, __ATOMIC_SEQ_CST) == 0) {
    k4a_image_release(c->depth);
    free(c);
  }
}

API uint8_t *k4a_image_get_buffer(image *im) { return im->buffer; }
API int k4a_image_get_width_pixels(image *im) { return im->width; }
API int k4a_image_get_height_pixels(image *im) { return im->height; }
API int k4a_image_get_stride_bytes(image *im) { return im->stride; }
API int k4a_image_get_format(image *im) { return im->format; }
API uint64_t k4a_image_get_device_timestamp_usec(image *im) { return im->device_us; }
API uint64_t k4a_image_get_system_timestamp_nsec(image *im) { return im->system_ns; }

/* A pinhole camera (the fake's lens has no distortion). */
API int k4a_calibration_2d_to_3d(const calibration_t *c, const float *p, float depth_mm, int source, int target,
                                 float *out, int *valid) {
  if (source != 0 || target != 0) return 1;
  const float *k = c->depth.intrinsics.parameters;
  *valid = depth_mm > 0.0f;
  out[0] = (p[0] - k[0]) / k[2] * depth_mm;
  out[1] = (p[1] - k[1]) / k[3] * depth_mm;
  out[2] = depth_mm;
  return 0;
}
