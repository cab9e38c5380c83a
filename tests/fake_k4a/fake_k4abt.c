/* A fake libk4abt.so.1.1 for the tests: a tracker with a queue of the script's size and a worker
 * that takes the script's time per capture, whose bodies are the script's frame with the capture's
 * device timestamp (found through libk4a's own functions, so it runs over the fake libk4a or a real
 * one). -DFAKE_BT_1_0: without 1.1's k4abt_frame_get_system_timestamp_nsec (Body Tracking 1.0.x);
 * -DFAKE_WITHOUT_POP_RESULT: a library that lacks a function. Test code, C99. */
#define _POSIX_C_SOURCE 200809L
#include "script.h"

#include <errno.h>
#include <pthread.h>
#include <stdbool.h>
#include <time.h>

#define API __attribute__((visibility("default")))

/* libk4a's, declared as documented. */
extern void *k4a_capture_get_depth_image(void *capture);
extern uint64_t k4a_image_get_device_timestamp_usec(void *image);
extern uint64_t k4a_image_get_system_timestamp_nsec(void *image);
extern void k4a_image_release(void *image);

typedef struct {
  int sensor_orientation, processing_mode;
  int32_t gpu_device_id;
  const char *model_path;
} configuration_t;

typedef struct {
  float position[3], orientation[4];
  int confidence_level;
} joint_t;

typedef struct frame {
  int refs;
  uint64_t device_us, system_ns;
  int num_bodies;
  fake_body bodies[FAKE_MAX_BODIES];
  struct frame *next;
} frame;

typedef struct {
  uint64_t device_us, system_ns;
} job;

typedef struct tracker {
  pthread_mutex_t lock;
  pthread_cond_t changed;
  pthread_t worker;
  job *jobs;
  int capacity, head, count, busy;
  frame *first, *last;
  bool shut;
  double process_ms;
  int popped, fail_pop_after; /* results given; the script's `fail pop N` (-1: never) */
} tracker;

static void add_ms(struct timespec *t, int32_t ms) {
  t->tv_sec += ms / 1000;
  t->tv_nsec += (long)(ms % 1000) * 1000000L;
  if (t->tv_nsec >= 1000000000L) t->tv_sec++, t->tv_nsec -= 1000000000L;
}

static bool has_room(const tracker *t) { return t->count < t->capacity || t->shut; }
static bool is_shut(const tracker *t) { return t->shut; }
/* The script's `fail pop N`, once N results are out: it gives no more and takes no more. */
static bool has_failed(const tracker *t) { return t->fail_pop_after >= 0 && t->popped >= t->fail_pop_after; }

/* With t->lock held: waits until `ready` or the timeout (ms; -1: forever); false on a timeout. */
static bool wait_until(tracker *t, bool (*ready)(const tracker *), int32_t timeout_ms) {
  struct timespec due;
  clock_gettime(CLOCK_REALTIME, &due);
  add_ms(&due, timeout_ms < 0 ? 0 : timeout_ms);
  while (!ready(t)) {
    if (timeout_ms == 0) return false;
    if (timeout_ms < 0) pthread_cond_wait(&t->changed, &t->lock);
    else if (pthread_cond_timedwait(&t->changed, &t->lock, &due) == ETIMEDOUT) return ready(t);
  }
  return true;
}

static void *work(void *arg) {
  tracker *t = (tracker *)arg;
  const fake_script *s = fake_script_get();
  pthread_mutex_lock(&t->lock);
  for (;;) {
    while (!t->count && !t->shut) pthread_cond_wait(&t->changed, &t->lock);
    if (t->shut) break;
    job j = t->jobs[t->head];
    t->head = (t->head + 1) % t->capacity;
    t->count--;
    t->busy = 1;
    pthread_cond_broadcast(&t->changed);
    pthread_mutex_unlock(&t->lock);
    if (t->process_ms > 0) {
      struct timespec d = {(time_t)(t->process_ms / 1000), (long)((t->process_ms - 1000 * (long)(t->process_ms / 1000)) * 1e6)};
      nanosleep(&d, NULL);
    }
    frame *f = (frame *)calloc(1, sizeof *f);
    f->refs = 1, f->device_us = j.device_us, f->system_ns = j.system_ns;
    const fake_event *e = fake_frame_at(s, j.device_us);
    if (e) {
      f->num_bodies = e->num_bodies;
      memcpy(f->bodies, e->bodies, (size_t)e->num_bodies * sizeof(fake_body));
    }
    pthread_mutex_lock(&t->lock);
    if (t->last) t->last->next = f;
    else t->first = f;
    t->last = f;
    t->busy = 0;
    pthread_cond_broadcast(&t->changed);
  }
  pthread_mutex_unlock(&t->lock);
  return NULL;
}

API int k4abt_tracker_create(const void *calibration, configuration_t config, tracker **out) {
  const fake_script *s = fake_script_get();
  (void)calibration;
  if (s->fail_tracker || config.processing_mode < 0 || config.processing_mode > 4) return 1;
  if (config.model_path) { /* like the SDK: a model that is not there does not start */
    FILE *f = fopen(config.model_path, "rb");
    if (!f) return 1;
    fclose(f);
  }
  tracker *t = (tracker *)calloc(1, sizeof *t);
  pthread_mutex_init(&t->lock, NULL);
  pthread_cond_init(&t->changed, NULL);
  t->capacity = s->queue > 0 ? s->queue : 1;
  t->jobs = (job *)calloc((size_t)t->capacity, sizeof(job));
  t->process_ms = s->process_ms;
  t->fail_pop_after = s->fail_pop_after;
  pthread_create(&t->worker, NULL, work, t);
  *out = t;
  return 0;
}

API int k4abt_tracker_enqueue_capture(tracker *t, void *capture, int32_t timeout_ms) {
  void *depth = k4a_capture_get_depth_image(capture);
  if (!depth) return 1;
  job j = {k4a_image_get_device_timestamp_usec(depth), k4a_image_get_system_timestamp_nsec(depth)};
  k4a_image_release(depth);
  pthread_mutex_lock(&t->lock);
  if (t->shut) {
    pthread_mutex_unlock(&t->lock);
    return 1;
  }
  if (has_failed(t)) { /* a crashed tracker's queue never drains */
    const bool shut = wait_until(t, is_shut, timeout_ms);
    pthread_mutex_unlock(&t->lock);
    return shut ? 1 : 2;
  }
  if (!wait_until(t, has_room, timeout_ms)) {
    pthread_mutex_unlock(&t->lock);
    return 2;
  }
  t->jobs[(t->head + t->count) % t->capacity] = j;
  t->count++;
  pthread_cond_broadcast(&t->changed);
  pthread_mutex_unlock(&t->lock);
  return 0;
}

#ifndef FAKE_WITHOUT_POP_RESULT
static bool has_result(const tracker *t) { return t->first || t->shut; }

API int k4abt_tracker_pop_result(tracker *t, frame **out, int32_t timeout_ms) {
  pthread_mutex_lock(&t->lock);
  if (has_failed(t)) { /* a lost GPU, a crashed tracker */
    pthread_mutex_unlock(&t->lock);
    return 1;
  }
  bool ready = wait_until(t, has_result, timeout_ms);
  if (!t->first) {
    pthread_mutex_unlock(&t->lock);
    return ready ? 1 : 2; /* shut down: failed; else a timeout */
  }
  frame *f = t->first;
  t->first = f->next;
  if (!t->first) t->last = NULL;
  t->popped++;
  pthread_mutex_unlock(&t->lock);
  *out = f;
  return 0;
}
#endif

API void k4abt_tracker_shutdown(tracker *t) {
  pthread_mutex_lock(&t->lock);
  t->shut = true;
  pthread_cond_broadcast(&t->changed);
  pthread_mutex_unlock(&t->lock);
}

API void k4abt_tracker_destroy(tracker *t) {
  k4abt_tracker_shutdown(t);
  pthread_join(t->worker, NULL);
  while (t->first) {
    frame *f = t->first;
    t->first = f->next;
    free(f);
  }
  free(t->jobs);
  free(t);
}

API void k4abt_frame_release(frame *f) {
  if (f && __atomic_sub_fetch(&f->refs, 1, __ATOMIC_SEQ_CST) == 0) free(f);
}

API uint32_t k4abt_frame_get_num_bodies(frame *f) { return (uint32_t)f->num_bodies; }

API int k4abt_frame_get_body_skeleton(frame *f, uint32_t index, joint_t *joints) {
  if ((int)index >= f->num_bodies) return 1;
  const fake_body *b = &f->bodies[index];
  for (int j = 0; j < FAKE_JOINTS; j++) {
    memcpy(joints[j].position, b->xyz[j], sizeof joints[j].position);
    joints[j].orientation[0] = 1.0f;
    joints[j].orientation[1] = joints[j].orientation[2] = joints[j].orientation[3] = 0.0f;
    joints[j].confidence_level = b->confidence[j];
  }
  return 0;
}

API uint32_t k4abt_frame_get_body_id(frame *f, uint32_t index) {
  return (int)index < f->num_bodies ? f->bodies[index].id : 0xFFFFFFFFu;
}

API uint64_t k4abt_frame_get_device_timestamp_usec(frame *f) { return f->device_us; }

#ifndef FAKE_BT_1_0
API uint64_t k4abt_frame_get_system_timestamp_nsec(frame *f) { return f->system_ns; }
#endif
