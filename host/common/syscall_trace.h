/* Test-only: the calls the durability test's interposer recorded (syscall_trace.c). */
#ifndef IMPASTO_COMMON_SYSCALL_TRACE_H_
#define IMPASTO_COMMON_SYSCALL_TRACE_H_

#ifdef __cplusplus
extern "C" {
#endif

#define IMPASTO_TRACE_MAX 256

typedef struct {
  char call[16]; /* "fsync", "rename", "renameat2", "link", "unlink" */
  char a[4096];  /* the path fsync'd, renamed or unlinked (resolved by /proc for fsync) */
  char b[4096];  /* a rename's or link's destination */
} impasto_trace_entry;

void impasto_trace_reset(void);
int impasto_trace_count(void);
const impasto_trace_entry* impasto_trace_at(int i);
/* While on, renameat2 fails with EINVAL, as on a filesystem without RENAME_NOREPLACE. */
void impasto_trace_renameat2_einval(int on);
/* The next unlink of exactly `path` fails with EACCES. */
void impasto_trace_fail_unlink(const char* path);

#ifdef __cplusplus
}
#endif

#endif
