// The project's random draws, the same numbers for the same seed on every standard library: a std::mt19937_64
// seeded explicitly, and uniforms made from its top 53 bits (the <random> distributions' algorithms differ between
// standard libraries).
#pragma once

#include <random>

namespace caging {

// A uniform double in [0, 1) from one draw.
inline double Uniform01(std::mt19937_64& rng) { return static_cast<double>(rng() >> 11) * 0x1.0p-53; }

}  // namespace caging
