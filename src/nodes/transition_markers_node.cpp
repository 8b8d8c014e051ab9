// transition_markers_node: shows exploration data in rviz. Subscribes to
// `transitions` (live from explorer_node, or `rosbag play` of a data set) and
// publishes `transition_markers`: one point cloud per fingertip of the states
// reached, the newest ~max_points of each, in the hand frame (from get_info;
// ~frame overrides it).
#include <ros/ros.h>
#include <visualization_msgs/MarkerArray.h>

#include <deque>

#include "modex/GetHandInfo.h"
#include "modex/Transition.h"

int main(int argc, char** argv) {
  ros::init(argc, argv, "transition_markers");
  ros::NodeHandle nh, pnh("~");
  const int max_points = pnh.param("max_points", 5000);
  std::string frame = pnh.param<std::string>("frame", "");
  if (frame.empty()) {
    modex::GetHandInfo info;
    ros::ServiceClient c = nh.serviceClient<modex::GetHandInfo>("get_info");
    frame = c.waitForExistence(ros::Duration(2.0)) && c.call(info) ? info.response.hand_frame : "world";
  }
  std::vector<std::deque<geometry_msgs::Point>> clouds;
  long malformed = 0;
  ros::Publisher pub = nh.advertise<visualization_msgs::MarkerArray>("transition_markers", 1, true);
  const boost::function<void(const modex::Transition::ConstPtr&)> on_transition = [&](const auto& t) {
    if (t->next_state.empty() || t->next_state.size() % 3 != 0) {
      ROS_WARN_THROTTLE(5, "transition_markers: ignoring a transition with %zu state values [%ld so far]",
                        t->next_state.size(), ++malformed);
      return;
    }
    const size_t fingers = t->next_state.size() / 3;
    if (clouds.size() != fingers) clouds.assign(fingers, {});
    for (size_t k = 0; k < fingers; ++k) {
      geometry_msgs::Point p;
      p.x = t->next_state[3 * k];
      p.y = t->next_state[3 * k + 1];
      p.z = t->next_state[3 * k + 2];
      if (!std::isfinite(p.x + p.y + p.z)) continue;
      clouds[k].push_back(p);
      if (static_cast<int>(clouds[k].size()) > max_points) clouds[k].pop_front();
    }
  };
  ros::Subscriber sub = nh.subscribe<modex::Transition>("transitions", 1000, on_transition);
  ros::Timer timer = nh.createTimer(ros::Duration(0.5), [&](const ros::TimerEvent&) {
    visualization_msgs::MarkerArray array;
    for (size_t k = 0; k < clouds.size(); ++k) {
      visualization_msgs::Marker m;
      m.header.frame_id = frame;
      m.header.stamp = ros::Time::now();
      m.ns = "explored_fingertips";
      m.id = static_cast<int>(k);
      m.type = visualization_msgs::Marker::POINTS;
      m.pose.orientation.w = 1;
      m.scale.x = m.scale.y = 0.002;
      const float hue = static_cast<float>(k) / std::max<size_t>(1, clouds.size());
      m.color.r = 1.0f - hue;
      m.color.g = 0.4f + 0.6f * hue;
      m.color.b = hue;
      m.color.a = 0.8f;
      m.points.assign(clouds[k].begin(), clouds[k].end());
      array.markers.push_back(m);
    }
    if (!array.markers.empty()) pub.publish(array);
  });
  ros::spin();
  return 0;
}
