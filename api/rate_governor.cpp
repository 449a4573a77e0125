#include "api/rate_governor.hpp"

#include <algorithm>
#include <cassert>
#include <cmath>

namespace semmap::api {

bool RateGovernorOptions::isValid(std::string* why) const {
  auto fail = [&](const char* m) {
    if (why) *why = m;
    return false;
  };
  if (!(std::isfinite(min_per_s) && min_per_s > 0)) return fail("rate floor must be positive");
  if (!(std::isfinite(max_per_s) && max_per_s >= min_per_s)) return fail("rate ceiling must be at least the floor");
  if (!(decrease > 0 && decrease < 1)) return fail("decrease must be in (0, 1)");
  if (!(increase_fraction > 0 && increase_fraction <= 1)) return fail("increase_fraction must be in (0, 1]");
  if (!(behind_fill > 0 && behind_fill < 1)) return fail("behind_fill must be in (0, 1)");
  return true;
}

RateGovernor::RateGovernor(const RateGovernorOptions& options) : options_(options), rate_(options.max_per_s) {
  assert(options.isValid());
}

double RateGovernor::update(const PipelineSample& sample) {
  const bool dropped = last_dropped_ && sample.frames_dropped > *last_dropped_;
  last_dropped_ = sample.frames_dropped;
  const bool filling = sample.queue_capacity > 0 &&
                       static_cast<double>(sample.queue_depth) > options_.behind_fill * static_cast<double>(sample.queue_capacity);
  if (dropped || filling) {
    rate_ = std::max(options_.min_per_s, rate_ * options_.decrease);
  } else if (sample.queue_depth <= 1) {
    rate_ = std::min(options_.max_per_s, rate_ + options_.increase_fraction * options_.max_per_s);
  }
  return rate_;
}

}  // namespace semmap::api
