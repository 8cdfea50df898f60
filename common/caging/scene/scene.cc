#include "caging/scene/scene.h"

#include <algorithm>
#include <cmath>
#include <limits>

namespace caging {

double Scene::chord_m() const { return 2.0 * formation_radius_m * std::sin(M_PI / robots()); }

long Scene::periods_per_second() const {
  const double per_second = 1.0 / dt_s;
  if (!(per_second < 1e18)) return std::numeric_limits<long>::max();
  return std::max(1L, std::lround(per_second));
}

}  // namespace caging
