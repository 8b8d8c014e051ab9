// rotate_latency_bench: the XHAND rotation's latency budget at 10 Hz (issue 15,
// docs/benchmarks.md), measured by planner_node's ~rotate itself on a hand that
// runs on its own clock (the emulated XHAND behind the wire protocol and the
// bridge, or a real one): per planned step, the camera image's stamp -> its tag
// pose at the planner, the plan, the command -> the first hand state after it,
// and the period between commands. Calls ~rotate ~calls times (~steps each) and
// prints p50 / p99 per stage, and writes them to ~csv when given.
//   scripts/bench_real_inhand_latency.sh [model] (launches real_inhand.launch wire:=true)
#include <ros/ros.h>
#include <sensor_msgs/Image.h>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <fstream>
#include <mutex>
#include <string>
#include <vector>

#include "modex/ResetHand.h"
#include "modex/Rotate.h"

namespace {
double quantile(std::vector<double> v, double q) {
  if (v.empty()) return NAN;
  std::sort(v.begin(), v.end());
  return v[std::min(v.size() - 1, static_cast<size_t>(std::floor(q * static_cast<double>(v.size()))))];
}
}  // namespace

int main(int argc, char** argv) {
  ros::init(argc, argv, "rotate_latency_bench");
  ros::NodeHandle pnh("~");
  const int calls = pnh.param("calls", 3), steps = pnh.param("steps", 100);
  const std::string csv = pnh.param<std::string>("csv", "");
  // ~random: exploration calls instead (their yaw changes are printed); ~reset: a
  // simulated hand reset before each call (lockstep scenes only)
  const bool random = pnh.param("random", false), reset = pnh.param("reset", false);
  // ~strip_dir: the tracker's debug images (the detection drawn) during the first call,
  // one every ~strip_every s, as strip_<k>.ppm (docs/real_inhand.md's strip of a rotation)
  const std::string strip_dir = pnh.param<std::string>("strip_dir", "");
  const double strip_every = pnh.param("strip_every", 1.0);
  std::mutex strip_mutex;
  bool strip_on = false;
  int strip_count = 0;
  ros::WallTime strip_next;
  ros::Subscriber strip_sub;
  ros::AsyncSpinner spinner(1);
  if (!strip_dir.empty()) {
    ros::NodeHandle nh;
    strip_sub = nh.subscribe<sensor_msgs::Image>("/tag_tracker/debug_image", 2,
        boost::function<void(const sensor_msgs::Image::ConstPtr&)>([&](const sensor_msgs::Image::ConstPtr& m) {
          std::lock_guard<std::mutex> lock(strip_mutex);
          if (!strip_on || ros::WallTime::now() < strip_next || m->encoding != "bgr8") return;
          strip_next = ros::WallTime::now() + ros::WallDuration(strip_every);
          const std::string path = strip_dir + "/strip_" + std::to_string(strip_count++) + ".ppm";
          FILE* f = std::fopen(path.c_str(), "wb");
          if (!f) return;
          std::fprintf(f, "P6\n%u %u\n255\n", m->width, m->height);
          for (unsigned y = 0; y < m->height; ++y) {
            const unsigned char* row = m->data.data() + y * m->step;
            for (unsigned x = 0; x < m->width; ++x) {
              const unsigned char rgb[3] = {row[3 * x + 2], row[3 * x + 1], row[3 * x]};
              std::fwrite(rgb, 1, 3, f);
            }
          }
          std::fclose(f);
        }));
    spinner.start();
  }
  if (!ros::service::waitForService("/planner/rotate", ros::Duration(60))) {
    std::fprintf(stderr, "rotate_latency_bench: /planner/rotate is not up after 60 s\n");
    return 1;
  }
  ros::WallDuration(3.0).sleep();  // the camera and the tracker running
  std::vector<double> pose, plan, state, cycle;
  int held = 0, total = 0;
  for (int c = 0; c < calls; ++c) {
    if (reset) {
      modex::ResetHand h;
      h.request.seed = static_cast<std::uint64_t>(c);
      if (!ros::service::call("/hand/reset", h) || !h.response.success) {
        std::fprintf(stderr, "rotate_latency_bench: reset failed: %s\n", h.response.message.c_str());
        return 1;
      }
      ros::WallDuration(0.3).sleep();
    }
    modex::Rotate r;
    r.request.random_actions = random;
    r.request.rotation = pnh.hasParam("rotation_deg") ? pnh.param("rotation_deg", 45.0) * M_PI / 180 : 0.5 + 0.3 * c;
    r.request.max_steps = steps;
    r.request.seed = static_cast<std::uint64_t>(c);
    {
      std::lock_guard<std::mutex> lock(strip_mutex);
      strip_on = c == 0 && !strip_dir.empty();
    }
    const bool ok = ros::service::call("/planner/rotate", r);
    {
      std::lock_guard<std::mutex> lock(strip_mutex);
      strip_on = false;
    }
    if (!ok || !r.response.success) {
      std::fprintf(stderr, "rotate_latency_bench: ~rotate failed: %s\n", r.response.message.c_str());
      return 1;
    }
    std::printf("call %d: %s\n", c, r.response.message.c_str());
    pose.insert(pose.end(), r.response.pose_latency_ms.begin(), r.response.pose_latency_ms.end());
    plan.insert(plan.end(), r.response.step_ms.begin(), r.response.step_ms.end());
    state.insert(state.end(), r.response.state_latency_ms.begin(), r.response.state_latency_ms.end());
    cycle.insert(cycle.end(), r.response.cycle_ms.begin(), r.response.cycle_ms.end());
    held += r.response.held_steps;
    total += r.response.steps;
  }
  // end to end: the image's stamp -> the command's effect seen in the hand's state
  std::vector<double> e2e;
  for (size_t k = 0; k < std::min({pose.size(), plan.size(), state.size()}); ++k) e2e.push_back(pose[k] + plan[k] + state[k]);
  int late = 0;
  for (double x : cycle) late += x > 110.0;  // a 10 Hz period missed by more than 10 %
  struct Row { const char* stage; const std::vector<double>* v; };
  const Row rows[] = {{"image stamp -> tag pose at the planner", &pose}, {"plan (CEM through the learned model)", &plan},
                      {"command -> hand state after it", &state}, {"end to end (sum per step)", &e2e},
                      {"period between commands", &cycle}};
  std::printf("\n| stage | p50 ms | p99 ms | n |\n|---|---|---|---|\n");
  std::ofstream out;
  if (!csv.empty()) {
    out.open(csv);
    out << "stage,p50_ms,p99_ms,n\n";
  }
  for (const Row& r : rows) {
    std::printf("| %s | %.1f | %.1f | %zu |\n", r.stage, quantile(*r.v, 0.5), quantile(*r.v, 0.99), r.v->size());
    if (out) out << '"' << r.stage << "\"," << quantile(*r.v, 0.5) << ',' << quantile(*r.v, 0.99) << ',' << r.v->size() << '\n';
  }
  std::printf("\n%d steps, %d held; periods over 110 ms: %d of %zu (%.1f %%)\n", total, held, late, cycle.size(),
              cycle.empty() ? 0.0 : 100.0 * late / static_cast<double>(cycle.size()));
  return 0;
}
