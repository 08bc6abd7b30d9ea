#pragma once
// Two robots' values side by side in one 128-bit register (docs/scaling.md, "Two robots per
// register"). A kernel written once over a lane type T runs with T = double for one robot and
// T = DoublePair for two: +, -, *, / and the comparisons act lane by lane, and SSE2's packed
// instructions round each lane exactly as the scalar ones do, so each lane gets the very bits
// the scalar kernel gets. Functions of libm are called lane by lane (per_lane), never replaced
// by a vector library with other results.
#include <cmath>
#include <cstdint>
#if defined(__SSE2__)
#include <emmintrin.h>
#endif

namespace consensus::plant {

/// Two doubles, one per robot (GCC's vector extension: operators act lane by lane; a scalar
/// operand is broadcast to both lanes).
typedef double DoublePair __attribute__((vector_size(16)));
/// The result of comparing two DoublePairs: all bits set in a lane where it holds.
typedef std::int64_t LaneMask __attribute__((vector_size(16)));

inline DoublePair make_pair(double first, double second) { return DoublePair{first, second}; }

/// IEEE square root (correctly rounded either way).
inline double lane_sqrt(double x) { return std::sqrt(x); }
inline DoublePair lane_sqrt(DoublePair x) {
#if defined(__SSE2__)
  return DoublePair(_mm_sqrt_pd(__m128d(x)));
#else
  return DoublePair{std::sqrt(x[0]), std::sqrt(x[1])};
#endif
}

/// f (a scalar function, such as libm's) applied to each lane.
template <class F>
double per_lane(const F& f, double x) {
  return f(x);
}
template <class F>
DoublePair per_lane(const F& f, DoublePair x) {
  return DoublePair{f(x[0]), f(x[1])};
}

/// `when_true` where `mask` holds, else `when_false`, lane by lane.
inline double select(bool mask, double when_true, double when_false) {
  return mask ? when_true : when_false;
}
inline DoublePair select(LaneMask mask, DoublePair when_true, DoublePair when_false) {
  return mask ? when_true : when_false;
}

/// Whether the mask holds in every lane.
inline bool all_lanes(bool mask) { return mask; }
inline bool all_lanes(LaneMask mask) { return (mask[0] & mask[1]) != 0; }

/// Lane `index` of a mask, as a bool.
inline bool lane(bool mask, int index) { return (void)index, mask; }
inline bool lane(LaneMask mask, int index) { return mask[index] != 0; }

}  // namespace consensus::plant
