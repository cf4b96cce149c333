/* Live heap counter: malloc, free and the rest of glibc's allocation functions replaced by
 * glibc's own (__libc_*), counting the allocations alive and their usable bytes.
 *
 * Two uses (docs/reliability.md, "Memory over a long run"):
 *  - linked into tests/test_memory: uw_heap_live() gives the counts in-process, so a test
 *    compares them after N and after 2N frames;
 *  - built as libuwheapcount.so and LD_PRELOADed into gst-launch-1.0 by `./uwar stress
 *    longrun`: with UWAR_HEAP_LOG=FILE set, a thread appends one line every
 *    UWAR_HEAP_LOG_INTERVAL seconds (default 1): "seconds allocations bytes rss_bytes".
 *    The variable is removed at start, so child processes (gst-plugin-scanner) do not log.
 *
 * The live heap is what RSS is not: RSS also holds freed memory glibc keeps in its arenas
 * (fragmentation, thresholds), while these counts move only when memory is allocated or
 * freed. A leak raises them frame after frame; allocator behaviour does not. */
#define _GNU_SOURCE
#include <errno.h>
#include <malloc.h>
#include <pthread.h>
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <time.h>
#include <unistd.h>

extern void *__libc_malloc(size_t);
extern void __libc_free(void *);
extern void *__libc_calloc(size_t, size_t);
extern void *__libc_realloc(void *, size_t);
extern void *__libc_memalign(size_t, size_t);

static long live_allocations, live_bytes;

static void count_in(void *p) {
  if (!p) return;
  __atomic_add_fetch(&live_allocations, 1, __ATOMIC_RELAXED);
  __atomic_add_fetch(&live_bytes, (long)malloc_usable_size(p), __ATOMIC_RELAXED);
}

static void count_out(void *p) {
  if (!p) return;
  __atomic_sub_fetch(&live_allocations, 1, __ATOMIC_RELAXED);
  __atomic_sub_fetch(&live_bytes, (long)malloc_usable_size(p), __ATOMIC_RELAXED);
}

void uw_heap_live(long *allocations, long *bytes) {
  if (allocations) *allocations = __atomic_load_n(&live_allocations, __ATOMIC_RELAXED);
  if (bytes) *bytes = __atomic_load_n(&live_bytes, __ATOMIC_RELAXED);
}

void *malloc(size_t n) {
  void *p = __libc_malloc(n);
  count_in(p);
  return p;
}

void free(void *p) {
  count_out(p);
  __libc_free(p);
}

void *calloc(size_t n, size_t size) {
  void *p = __libc_calloc(n, size);
  count_in(p);
  return p;
}

void *realloc(void *old, size_t n) {
  if (!old) return malloc(n);
  if (n == 0) {  /* glibc frees and returns NULL */
    free(old);
    return NULL;
  }
  long old_size = (long)malloc_usable_size(old);
  void *p = __libc_realloc(old, n);
  if (p) {  /* the same one allocation, maybe moved, maybe resized */
    __atomic_add_fetch(&live_bytes, (long)malloc_usable_size(p) - old_size, __ATOMIC_RELAXED);
  }
  return p;  /* NULL: old is untouched and still counted */
}

void *reallocarray(void *old, size_t n, size_t size) {
  size_t total;
  if (__builtin_mul_overflow(n, size, &total)) {
    errno = ENOMEM;
    return NULL;
  }
  return realloc(old, total);
}

void *memalign(size_t alignment, size_t n) {
  void *p = __libc_memalign(alignment, n);
  count_in(p);
  return p;
}

void *aligned_alloc(size_t alignment, size_t n) { return memalign(alignment, n); }

int posix_memalign(void **out, size_t alignment, size_t n) {
  if (alignment < sizeof(void *) || (alignment & (alignment - 1)) != 0) return EINVAL;
  void *p = memalign(alignment, n);
  if (!p) return ENOMEM;
  *out = p;
  return 0;
}

void *valloc(size_t n) { return memalign((size_t)sysconf(_SC_PAGESIZE), n); }

void *pvalloc(size_t n) {
  size_t page = (size_t)sysconf(_SC_PAGESIZE);
  return memalign(page, (n + page - 1) / page * page);
}

static char log_path[4096];
static double log_interval = 1.0;

static void *log_thread(void *arg) {
  (void)arg;
  FILE *f = fopen(log_path, "w");
  if (!f) return NULL;
  struct timespec t0, t;
  clock_gettime(CLOCK_MONOTONIC, &t0);
  for (;;) {
    long allocations, bytes, pages = 0, resident = 0;
    clock_gettime(CLOCK_MONOTONIC, &t);
    uw_heap_live(&allocations, &bytes);
    FILE *statm = fopen("/proc/self/statm", "r");
    if (statm) {
      if (fscanf(statm, "%ld %ld", &pages, &resident) != 2) resident = 0;
      fclose(statm);
    }
    fprintf(f, "%.3f %ld %ld %ld\n", (double)(t.tv_sec - t0.tv_sec) + 1e-9 * (double)(t.tv_nsec - t0.tv_nsec),
            allocations, bytes, resident * sysconf(_SC_PAGESIZE));
    fflush(f);
    usleep((useconds_t)(log_interval * 1e6));
  }
  return NULL;
}

__attribute__((constructor)) static void heapcount_start(void) {
  const char *path = getenv("UWAR_HEAP_LOG");
  if (!path || !*path || strlen(path) >= sizeof log_path) return;
  strcpy(log_path, path);
  const char *interval = getenv("UWAR_HEAP_LOG_INTERVAL");
  if (interval && atof(interval) > 0) log_interval = atof(interval);
  unsetenv("UWAR_HEAP_LOG");
  pthread_attr_t attr;
  pthread_t thread;
  pthread_attr_init(&attr);
  pthread_attr_setdetachstate(&attr, PTHREAD_CREATE_DETACHED);
  pthread_create(&thread, &attr, log_thread, NULL);
  pthread_attr_destroy(&attr);
}
