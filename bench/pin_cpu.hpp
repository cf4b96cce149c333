// Pins the calling thread, and every thread it starts later (they inherit it), to one CPU:
// the last one the process may use (under a cpuset that need not be CPU n - 1). The
// benchmarks that compare an element with its library call this first, so the two never
// differ by the core they landed on (its cache, its clock, the other core's load).
#pragma once

#include <sched.h>

#include <cstdio>

inline void pin_to_one_cpu() {
  cpu_set_t allowed, one;
  CPU_ZERO(&one);
  if (sched_getaffinity(0, sizeof(allowed), &allowed) == 0)
    for (int c = CPU_SETSIZE - 1; c >= 0; --c)
      if (CPU_ISSET(c, &allowed)) {
        CPU_SET(c, &one);
        break;
      }
  if (CPU_COUNT(&one) != 1 || sched_setaffinity(0, sizeof(one), &one) != 0)
    perror("bench: pinning to one CPU failed, running unpinned");
}
