/* Test-only interposer for the durability test (atomic_file_durability_test.cpp): the test
 * program defines fsync, rename, renameat2, link and unlink itself, so the calls that
 * atomic_file.cpp makes (linked into the same program) land here first.  Each is recorded
 * with the path it concerns, then passed to the C library's own function.  A test can also
 * make renameat2 report EINVAL (a filesystem without RENAME_NOREPLACE) and make the next
 * unlink of a given path fail, to reach atomic_file.cpp's fallback and undo paths.
 *
 * Why interpose rather than read the files afterwards: the order of fsync and rename is
 * invisible without a power cut, and it is the whole point of the rule (atomic_file.h). */
#define _GNU_SOURCE
#include "common/syscall_trace.h"

#include <dlfcn.h>
#include <errno.h>
#include <limits.h>
#include <stdio.h>
#include <string.h>
#include <unistd.h>

static impasto_trace_entry g_entries[IMPASTO_TRACE_MAX];
static int g_count;
static int g_renameat2_einval;
static char g_fail_unlink[PATH_MAX];

static void Record(const char* call, const char* a, const char* b) {
  if (g_count >= IMPASTO_TRACE_MAX) return;
  impasto_trace_entry* e = &g_entries[g_count++];
  snprintf(e->call, sizeof e->call, "%s", call);
  snprintf(e->a, sizeof e->a, "%s", a ? a : "");
  snprintf(e->b, sizeof e->b, "%s", b ? b : "");
}

/* The C library's own function.  dlsym returns an object pointer; memcpy converts it to a
 * function pointer without the cast ISO C forbids. */
#define REAL(fn, name)                   \
  __typeof__(&name) fn;                  \
  do {                                   \
    void* p_ = dlsym(RTLD_NEXT, #name);  \
    memcpy(&fn, &p_, sizeof fn);         \
  } while (0)

void impasto_trace_reset(void) {
  g_count = 0;
  g_renameat2_einval = 0;
  g_fail_unlink[0] = '\0';
}
int impasto_trace_count(void) { return g_count; }
const impasto_trace_entry* impasto_trace_at(int i) {
  return i >= 0 && i < g_count ? &g_entries[i] : NULL;
}
void impasto_trace_renameat2_einval(int on) { g_renameat2_einval = on; }
void impasto_trace_fail_unlink(const char* path) {
  snprintf(g_fail_unlink, sizeof g_fail_unlink, "%s", path);
}

int fsync(int fd) {
  char link[64];
  char path[PATH_MAX];
  snprintf(link, sizeof link, "/proc/self/fd/%d", fd);
  ssize_t n = readlink(link, path, sizeof path - 1);
  path[n > 0 ? n : 0] = '\0';
  Record("fsync", path, NULL);
  REAL(real, fsync);
  return real(fd);
}

int rename(const char* from, const char* to) {
  Record("rename", from, to);
  REAL(real, rename);
  return real(from, to);
}

int renameat2(int olddirfd, const char* from, int newdirfd, const char* to, unsigned int flags) {
  Record("renameat2", from, to);
  if (g_renameat2_einval) {
    errno = EINVAL;
    return -1;
  }
  REAL(real, renameat2);
  return real(olddirfd, from, newdirfd, to, flags);
}

int link(const char* from, const char* to) {
  Record("link", from, to);
  REAL(real, link);
  return real(from, to);
}

int unlink(const char* path) {
  Record("unlink", path, NULL);
  if (g_fail_unlink[0] != '\0' && strcmp(path, g_fail_unlink) == 0) {
    g_fail_unlink[0] = '\0';
    errno = EACCES;
    return -1;
  }
  REAL(real, unlink);
  return real(path);
}
