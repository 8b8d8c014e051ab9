// Waiting helpers for the rostests: poll a condition instead of sleeping a fixed
// time, so a loaded or a fast machine does not turn a race into a failure.
#pragma once
#include <ros/master.h>
#include <ros/ros.h>
#include <tf2_msgs/TFMessage.h>

#include <functional>
#include <string>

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

// How many nodes the master lists as publishing `topic` (-1 when it cannot be asked).
inline int registeredPublishers(const std::string& topic) {
  XmlRpc::XmlRpcValue args, result, payload;
  args[0] = ros::this_node::getName();
  if (!ros::master::execute("getSystemState", args, result, payload, false)) return -1;
  const XmlRpc::XmlRpcValue& publishers = payload[0];
  for (int i = 0; i < publishers.size(); ++i) {
    if (std::string(publishers[i][0]) == topic) return publishers[i][1].size();
  }
  return 0;
}

// A tf2_ros::TransformListener made just before: wait until every node publishing `topic`
// (/tf) is connected. tf is not latched, and in lockstep it comes only with a step, so a
// step taken before the listener connects is never seen. A probe subscriber made after
// the listener's connects after it (to the same publishers), so once the probe has every
// publisher the master lists, the listener has too; a short pause covers the handshake.
inline bool waitForTfPublishers(double seconds = 10.0, const std::string& topic = "/tf") {
  ros::NodeHandle nh;
  ros::Subscriber probe = nh.subscribe<tf2_msgs::TFMessage>(
      topic, 1, boost::function<void(const tf2_msgs::TFMessage::ConstPtr&)>([](const tf2_msgs::TFMessage::ConstPtr&) {}));
  const bool ok = waitUntil([&] {
    const int n = registeredPublishers(topic);
    return n > 0 && static_cast<int>(probe.getNumPublishers()) >= n;
  }, seconds);
  ros::WallDuration(0.2).sleep();
  return ok;
}

}  // namespace modex_test
