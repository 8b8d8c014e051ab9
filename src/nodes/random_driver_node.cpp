// random_driver_node: the README's first job. Asks a hand node (sim or real)
// for its info, drives it with uniform random normalised actions at its
// control rate for ~duration seconds, and prints what it measured: the state
// rate, command count, and each fingertip's range. Exits non-zero if the hand
// never answered or published nothing.
#include <ros/ros.h>

#include <Eigen/Core>
#include <cstdio>
#include <random>

#include "modex/GetHandInfo.h"
#include "modex/HandCommand.h"
#include "modex/HandState.h"
#include "modex/ros/conversions.h"

int main(int argc, char** argv) {
  ros::init(argc, argv, "random_driver");
  ros::NodeHandle nh, pnh("~");
  const double duration = pnh.param("duration", 5.0);
  const double wait = pnh.param("wait_for_hand", 30.0);
  std::mt19937_64 rng(static_cast<std::uint64_t>(pnh.param("seed", 1)));

  ros::ServiceClient info_client = nh.serviceClient<modex::GetHandInfo>("get_info");
  if (!info_client.waitForExistence(ros::Duration(wait))) {
    ROS_FATAL("random_driver: no hand answered %s within %.0f s", info_client.getService().c_str(), wait);
    return 1;
  }
  modex::GetHandInfo info;
  if (!info_client.call(info)) {
    ROS_FATAL("random_driver: %s failed", info_client.getService().c_str());
    return 1;
  }
  const auto& hand = info.response;
  const double rate = pnh.param("rate", 1.0 / (hand.skip_frames_sequential * hand.timestep));

  long states = 0;
  ros::WallTime first_state, last_state;
  Eigen::VectorXd lo, hi;
  auto on_state = [&](const modex::HandState::ConstPtr& msg) {
    const Eigen::VectorXd tips = modex::ros_bridge::fingertipVector(*msg);
    if (states == 0) {
      lo = hi = tips;
      first_state = ros::WallTime::now();
    }
    if (tips.size() == lo.size()) {
      lo = lo.cwiseMin(tips);
      hi = hi.cwiseMax(tips);
    }
    last_state = ros::WallTime::now();
    ++states;
  };
  ros::Subscriber sub = nh.subscribe<modex::HandState>("state", 100, on_state);
  ros::Publisher pub = nh.advertise<modex::HandCommand>("command", 10);

  std::uniform_real_distribution<double> uniform(-1.0, 1.0);
  ros::WallRate loop(rate);
  long commands = 0;
  const ros::WallTime start = ros::WallTime::now();
  while (ros::ok() && (ros::WallTime::now() - start).toSec() < duration) {
    modex::HandCommand cmd;
    cmd.header.stamp = ros::Time::now();
    cmd.action.resize(hand.action_dim);
    for (auto& a : cmd.action) a = uniform(rng);
    pub.publish(cmd);
    ++commands;
    ros::spinOnce();
    loop.sleep();
  }
  ros::spinOnce();

  if (states < 2) {
    ROS_FATAL("random_driver: received %ld states from hand '%s' in %.1f s", states, hand.name.c_str(), duration);
    return 1;
  }
  const double span = (last_state - first_state).toSec();
  std::printf("\nhand %s: %d actuators, %d fingertips, driven %.1f s with %ld random commands at %.1f Hz\n",
              hand.name.c_str(), hand.action_dim, hand.state_dim / 3, duration, commands, rate);
  std::printf("state messages: %ld at %.1f Hz\n", states, (states - 1) / span);
  std::printf("fingertip ranges in %s (m):\n", hand.hand_frame.c_str());
  for (int k = 0; k < hand.state_dim / 3; ++k) {
    const Eigen::Vector3d ext = hi.segment<3>(3 * k) - lo.segment<3>(3 * k);
    std::printf("  %-18s x[%+.3f %+.3f] y[%+.3f %+.3f] z[%+.3f %+.3f]  extent %.3f\n",
                hand.fingertip_names[k].c_str(), lo[3 * k], hi[3 * k], lo[3 * k + 1], hi[3 * k + 1], lo[3 * k + 2],
                hi[3 * k + 2], ext.norm());
  }
  std::fflush(stdout);
  return 0;
}
