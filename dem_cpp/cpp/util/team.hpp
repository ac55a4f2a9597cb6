// The calling thread's place in its OpenMP team: index and team size (0 of 1 without OpenMP).
#pragma once

#ifdef _OPENMP
#include <omp.h>
#endif

namespace floejam::dem {

struct TeamPlace {
  int tid;
  int nth;
};

inline TeamPlace team_place() {
#ifdef _OPENMP
  return {omp_get_thread_num(), omp_get_num_threads()};
#else
  return {0, 1};
#endif
}

}  // namespace floejam::dem
