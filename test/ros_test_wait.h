// Waiting helpers for the rostests: poll a condition instead of sleeping a fixed
// time, so a loaded or a fast machine does not turn a race into a failure.
#pragma once
#include <ros/ros.h>
#include <tf2_msgs/TFMessage.h>
#include <tf2_ros/buffer.h>

#include <functional>
#include <string>
#include <vector>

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

// A tf2_ros::TransformListener made just before has connected to every /tf publisher
// once it has heard each of them: tf is not latched, and in lockstep it comes only with a
// step, so a step taken before the listener connects is never seen (a subscriber's
// connections to its publishers are made one by one, in the background; counting
// another subscriber's connections does not tell). `publish` makes every publisher send
// once (a reset or a step); it is repeated, a second apart, until `tf` has every frame
// of `frames` relative to `fixed`, for at most `seconds`.
inline bool primeTfListener(const tf2_ros::Buffer& tf, const std::string& fixed, const std::vector<std::string>& frames,
                            const std::function<void()>& publish, double seconds = 15.0) {
  auto heard = [&] {
    for (const auto& f : frames)
      if (!tf.canTransform(fixed, f, ros::Time(0))) return false;
    return true;
  };
  const ros::WallTime t0 = ros::WallTime::now();
  while ((ros::WallTime::now() - t0).toSec() < seconds) {
    publish();
    if (waitUntil(heard, 1.0)) return true;
  }
  return false;
}

}  // namespace modex_test
