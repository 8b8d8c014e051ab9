// Waiting helpers for the rostests: poll a condition instead of sleeping a fixed
// time, so a loaded or a fast machine does not turn a race into a failure.
#pragma once
#include <ros/ros.h>

#include <functional>

namespace modex_test {

// True once `ready` holds, polled every 10 ms for at most `seconds` (wall time).
inline bool waitUntil(const std::function<bool()>& ready, double seconds) {
  const ros::WallTime t0 = ros::WallTime::now();
  while (!ready()) {
    if ((ros::WallTime::now() - t0).toSec() > seconds) return false;
    ros::WallDuration(0.01).sleep();
  }
  return true;
}

// A message published before its subscriber has connected is lost (or, latched,
// arrives at an unknown time): wait for the connection first.
inline bool waitForSubscriber(const ros::Publisher& pub, double seconds = 10.0) {
  return waitUntil([&] { return pub.getNumSubscribers() > 0; }, seconds);
}

}  // namespace modex_test
