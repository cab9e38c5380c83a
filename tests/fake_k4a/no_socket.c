/* Preloaded (LD_PRELOAD) by the tests: a system where socket() fails, as when the process is out of
 * file descriptors, so that mvmocap-sensor's "no socket" fault can be seen. Test code, C99. */
#include <errno.h>

__attribute__((visibility("default"))) int socket(int domain, int type, int protocol) {
  (void)domain, (void)type, (void)protocol;
  errno = EMFILE;
  return -1;
}
