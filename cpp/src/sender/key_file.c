/* mvm_read_key_file: a sensor's key from the key file `mvmocap keys` writes (docs/protocol.md, "Key
 * file"), with the same checks as the server's reader: every line is checked, not only the
 * sensor's, so that a file the server refuses is refused here too. */
#include "mvmocap/sender.h"

#include <ctype.h>
#include <errno.h>
#include <stdarg.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

static int fail(char *error, size_t error_size, int code, const char *format, ...) {
  if (error != NULL && error_size > 0) {
    va_list args;
    va_start(args, format);
    vsnprintf(error, error_size, format, args);
    va_end(args);
  }
  return code;
}

static int hex_digit(char c) {
  if (c >= '0' && c <= '9') return c - '0';
  if (c >= 'a' && c <= 'f') return c - 'a' + 10;
  if (c >= 'A' && c <= 'F') return c - 'A' + 10;
  return -1;
}

/* The next word of *p (skipping blanks), NUL-terminated in place; NULL at the end of the line. */
static char *word(char **p) {
  char *start = *p, *end;
  while (*start != '\0' && isspace((unsigned char)*start)) ++start;
  if (*start == '\0') return NULL;
  end = start;
  while (*end != '\0' && !isspace((unsigned char)*end)) ++end;
  if (*end != '\0') *end++ = '\0';
  *p = end;
  return start;
}

int mvm_read_key_file(const char *path, uint16_t sensor_id, uint8_t *key, size_t *key_len, char *error,
                      size_t error_size) {
  char line[1024];
  unsigned char seen[65535 / 8 + 1];
  int number = 0, found = 0;
  FILE *f;
  if (error != NULL && error_size > 0) error[0] = '\0';
  if (path == NULL || key == NULL || key_len == NULL || sensor_id == MVM_FUSED_SENSOR_ID)
    return fail(error, error_size, MVM_EINVAL, "a NULL argument, or sensor id 65535");
  f = fopen(path, "r");
  if (f == NULL) return fail(error, error_size, MVM_EFILE, "key file '%s' does not open: %s", path, strerror(errno));
  memset(seen, 0, sizeof seen);
  while (fgets(line, sizeof line, f) != NULL) {
    char *p = line, *id_text, *hex, *extra, *end;
    long id;
    size_t digits, i;
    ++number;
    if (strchr(line, '\n') == NULL && !feof(f)) {
      fclose(f);
      return fail(error, error_size, MVM_EKEY, "key file '%s' line %d: longer than %d characters", path, number,
                  (int)sizeof line - 2);
    }
    id_text = word(&p);
    if (id_text == NULL || id_text[0] == '#') continue;
    hex = word(&p);
    extra = word(&p);
    if (hex == NULL || (extra != NULL && extra[0] != '#')) {
      fclose(f);
      return fail(error, error_size, MVM_EKEY, "key file '%s' line %d: expected '<sensor id> <key as hex>'", path,
                  number);
    }
    errno = 0;
    id = strtol(id_text, &end, 10);
    if (*end != '\0' || errno != 0 || id < 0 || id > 65534) {
      fclose(f);
      return fail(error, error_size, MVM_EKEY, "key file '%s' line %d: sensor id '%s' is not an integer 0..65534",
                  path, number, id_text);
    }
    if (seen[id / 8] & (1u << (id % 8))) {
      fclose(f);
      return fail(error, error_size, MVM_EKEY, "key file '%s' line %d: sensor %ld has a key already", path, number,
                  id);
    }
    seen[id / 8] |= (unsigned char)(1u << (id % 8));
    digits = strlen(hex);
    if (digits % 2 != 0 || digits < 32 || digits > 128) {
      fclose(f);
      return fail(error, error_size, MVM_EKEY, "key file '%s' line %d: sensor %ld: %u hex digits (a key is 32 to "
                  "128, an even number)", path, number, id, (unsigned)digits);
    }
    for (i = 0; i < digits; ++i)
      if (hex_digit(hex[i]) < 0) {
        fclose(f);
        return fail(error, error_size, MVM_EKEY, "key file '%s' line %d: sensor %ld: '%c' is not a hex digit", path,
                    number, id, hex[i]);
      }
    if (id == sensor_id) {
      for (i = 0; i < digits / 2; ++i) key[i] = (uint8_t)(hex_digit(hex[2 * i]) * 16 + hex_digit(hex[2 * i + 1]));
      *key_len = digits / 2;
      found = 1;
    }
  }
  if (ferror(f)) {
    fclose(f);
    return fail(error, error_size, MVM_EFILE, "key file '%s' does not read", path);
  }
  fclose(f);
  if (!found) return fail(error, error_size, MVM_EKEY, "key file '%s' has no key for sensor %u", path, sensor_id);
  return MVM_OK;
}
