// CPU time of the calling thread, for the benchmarks: other processes on a shared machine
// do not count, and each side is measured on the thread that does the work.
#pragma once

#include <time.h>

inline double thread_ms() {
  timespec ts;
  clock_gettime(CLOCK_THREAD_CPUTIME_ID, &ts);
  return ts.tv_sec * 1e3 + ts.tv_nsec / 1e6;
}
