// online_adaptation_study_node: the online adaptation study (issue 16, item 4)
// through ROS. It drives a planner_node (~reach, with or without ~adapt) on a
// sim_hand_node in lockstep: a stream of targets, the hand never reset between
// them, a fault injected with the hand's set_fault after ~fault_after targets.
// The stream, the blocks and the CSV rows are the in-process study's
// (plan/online_study.h), so `modex eval adaptation --online --through ros` and
// the in-process run can be read side by side. Appends its rows to ~output and
// exits (launch/adaptation_online.launch makes it required, so the launch ends).
//
// Parameters: ~hand, ~setting, ~scenario ("broken <actuator>" or "fatigue <level> (all)"),
// ~targets (400), ~fault_after (150), ~block (25), ~steps (MPC steps per target:
// 3 quasi-static, 50 sequential), ~seed (0), ~output (CSV path), ~planner (/planner),
// ~hand_namespace (/hand), ~wait (60 s for the services).
#include <ros/ros.h>

#include <chrono>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <mutex>

#include "modex/AdaptationStatus.h"
#include "modex/GetHandInfo.h"
#include "modex/Reach.h"
#include "modex/ResetHand.h"
#include "modex/SetActuatorFault.h"
#include "modex/core/error.h"
#include "modex/core/sim_hand.h"
#include "modex/plan/online_study.h"

using namespace modex;

namespace {

// The scenario named `name`, as plan::adaptationScenarios names them.
plan::AdaptationScenario scenarioNamed(const HandDescription& hand, const std::string& name) {
  // one named broken actuator: an empty list would make adaptationScenarios pick four of its own
  std::vector<std::string> broken{hand.actuators.front()};
  std::vector<double> fatigue;
  if (name.rfind("broken ", 0) == 0) broken = {name.substr(7)};
  if (name.rfind("fatigue ", 0) == 0) {
    try {
      fatigue = {std::stod(name.substr(8))};
    } catch (const std::exception&) {
      throw Error("~scenario '" + name + "': no fatigue level after 'fatigue '");
    }
  }
  std::string known;
  for (const auto& s : plan::adaptationScenarios(hand, broken, fatigue, {})) {
    if (s.name == name) return s;
    known += (known.empty() ? "" : ", ") + ("'" + s.name + "'");
  }
  throw Error("~scenario '" + name + "' is not a scenario of " + hand.name +
              " (expected 'broken <actuator>' or 'fatigue <level in [0, 1]> (all)'; for these values: " + known + ")");
}

struct StatusLog {
  std::mutex mutex;
  modex::AdaptationStatus last;
  bool any = false;
  long declared_step = -1, first_swap_step = -1;
  void add(const modex::AdaptationStatus& s) {
    std::lock_guard<std::mutex> lock(mutex);
    last = s;
    any = true;
    if (s.fault_declared && declared_step < 0) declared_step = s.step;
    if (s.swaps > 0 && first_swap_step < 0) first_swap_step = s.step;
  }
};

int run(ros::NodeHandle& nh, ros::NodeHandle& pnh) {
  const HandDescription hand = loadHand(pnh.param<std::string>("hand", "allegro"));
  const Setting setting = parseSetting(pnh.param<std::string>("setting", "quasi_static"));
  const plan::AdaptationScenario scenario = scenarioNamed(hand, pnh.param<std::string>("scenario", ""));
  const int count = pnh.param("targets", 400), fault_after = pnh.param("fault_after", 150);
  const int block = pnh.param("block", 25);
  const int steps_per_target = pnh.param("steps", setting == Setting::kQuasiStatic ? 3 : 50);
  const auto seed = static_cast<std::uint64_t>(pnh.param("seed", 0));
  const std::string output = pnh.param<std::string>("output", "");
  const std::string planner_ns = pnh.param<std::string>("planner", "/planner");
  const std::string hand_ns = pnh.param<std::string>("hand_namespace", "/hand");
  if (output.empty()) throw Error("~output (the CSV the rows are appended to) is not set");
  if (count <= fault_after || fault_after < 0 || block < 1 || steps_per_target < 1) {
    throw Error("~targets must be more than ~fault_after >= 0, ~block and ~steps >= 1");
  }
  const bool adapt = ros::param::param(planner_ns + "/adapt", false);
  const std::string key = plan::onlineStudyRunKey(hand.name, setting, scenario.name, adapt, seed);

  ros::ServiceClient info = nh.serviceClient<modex::GetHandInfo>(hand_ns + "/get_info");
  ros::ServiceClient reset = nh.serviceClient<modex::ResetHand>(hand_ns + "/reset");
  ros::ServiceClient fault = nh.serviceClient<modex::SetActuatorFault>(hand_ns + "/set_fault");
  // persistent: one connection for the thousands of calls of a stream (a new one per call can fail under load)
  ros::ServiceClient reach = nh.serviceClient<modex::Reach>(planner_ns + "/reach", true);
  const ros::Duration wait(pnh.param("wait", 60.0));
  for (auto* c : {&info, &reset, &fault, &reach}) {
    if (!c->waitForExistence(wait)) throw Error("no service " + c->getService() + " within the ~wait seconds");
  }
  modex::GetHandInfo hi;
  if (!info.call(hi)) throw Error(info.getService() + " failed");
  if (hi.response.name != hand.name) {
    throw Error("the hand at " + hand_ns + " is '" + hi.response.name + "', the study's ~hand is '" + hand.name + "'");
  }

  StatusLog statuses;
  ros::Subscriber sub = nh.subscribe<modex::AdaptationStatus>(
      planner_ns + "/adaptation", 1000,
      boost::function<void(const modex::AdaptationStatus::ConstPtr&)>([&](const auto& s) { statuses.add(*s); }));

  const std::vector<torch::Tensor> targets =
      plan::targetsUnderFault(SimModel::load(hand), scenario, setting, count, seed);
  modex::ResetHand rh;
  rh.request.seed = seed;
  if (!reset.call(rh) || !rh.response.success) throw Error(reset.getService() + " refused: " + rh.response.message);
  ROS_INFO("online_adaptation_study: %s %s, %s, adaptation %s: %d targets, the fault after %d", hand.name.c_str(),
           settingName(setting).c_str(), scenario.name.c_str(), adapt ? "on" : "off", count, fault_after);

  plan::OnlineStudyRun result;
  plan::OnlineBlocks blocks(block, count);
  long steps = 0;
  const auto t0 = std::chrono::steady_clock::now();
  for (int t = 0; t < count && ros::ok(); ++t) {
    if (t == fault_after) {
      {
        std::lock_guard<std::mutex> lock(statuses.mutex);
        if (adapt && (!statuses.any || statuses.last.phase == "calibrating")) {
          throw Error("the planner's adaptation is still calibrating after " + std::to_string(steps) +
                      " healthy steps: raise ~fault_after or lower the planner's ~adapt_calibration_steps");
        }
      }
      std::vector<std::string> names{"*"};  // every actuator: one call
      if (static_cast<int>(scenario.actuators.size()) != hand.action_dim) {
        names.clear();
        for (int id : scenario.actuators) names.push_back(hand.actuators[id]);
      }
      for (const auto& name : names) {
        modex::SetActuatorFault f;
        f.request.actuator = name;
        f.request.fault = scenario.kind == FaultKind::kBroken ? "broken" : "fatigue";
        f.request.scale = scenario.scale;
        if (!fault.call(f) || !f.response.success) {
          throw Error(fault.getService() + " refused " + name + ": " + f.response.message);
        }
      }
      result.fault_step = steps;
      ROS_INFO("online_adaptation_study: %s injected after %d targets, %ld steps", scenario.name.c_str(), t, steps);
    }
    modex::Reach r;
    const torch::Tensor target = targets[t].to(torch::kFloat64).contiguous();
    r.request.target.assign(target.data_ptr<double>(), target.data_ptr<double>() + target.numel());
    r.request.method = "modex";
    r.request.max_steps = steps_per_target;
    for (int attempt = 1; !reach.call(r); ++attempt) {
      // the transport failed (the planner answered every valid request so far): reconnect and retry;
      // the target may then be reached twice, which the stream tolerates
      if (attempt == 3) throw Error(reach.getService() + " failed 3 times on target " + std::to_string(t));
      ROS_WARN("online_adaptation_study: %s failed on target %d; reconnecting", reach.getService().c_str(), t);
      reach = nh.serviceClient<modex::Reach>(planner_ns + "/reach", true);
      if (!reach.waitForExistence(wait)) throw Error("no service " + reach.getService() + " within the ~wait seconds");
    }
    if (!r.response.success) throw Error(reach.getService() + " refused target " + std::to_string(t) + ": " + r.response.message);
    steps += r.response.steps;
    int swaps = 0;
    std::string phase = "off";
    if (adapt) {
      // statuses of the reach's steps arrive on the spinner thread; wait for the last one
      const ros::WallTime give_up = ros::WallTime::now() + ros::WallDuration(2.0);
      while (ros::ok() && ros::WallTime::now() < give_up) {
        {
          std::lock_guard<std::mutex> lock(statuses.mutex);
          if (statuses.any && statuses.last.step >= steps) break;
        }
        ros::WallDuration(0.002).sleep();
      }
      std::lock_guard<std::mutex> lock(statuses.mutex);
      swaps = statuses.last.swaps;
      phase = statuses.last.phase;
    }
    blocks.add(r.response.reached, r.response.final_error_m, steps, swaps, phase);
    if ((t + 1) % block == 0) {
      const auto& b = blocks.blocks().back();
      ROS_INFO("online_adaptation_study: targets %d-%d: success %.2f, %.1f mm, %ld steps, phase %s, %d swaps",
               b.first_target, b.first_target + b.targets - 1, b.success, b.mean_error_mm, b.steps_end,
               b.phase.c_str(), b.swaps);
    }
  }
  if (!ros::ok()) throw Error("stopped before the stream's end; no rows written");
  result.blocks = blocks.blocks();
  {
    std::lock_guard<std::mutex> lock(statuses.mutex);
    result.declared_step = statuses.declared_step;
    result.first_swap_step = statuses.first_swap_step;
  }
  const bool fresh = !std::filesystem::exists(output);
  if (!std::filesystem::path(output).parent_path().empty()) {
    std::filesystem::create_directories(std::filesystem::path(output).parent_path());
  }
  std::ofstream f(output, std::ios::app);
  if (fresh) f << plan::kOnlineStudyCsvHeader << "\n";
  f << plan::onlineStudyCsvRows(hand.name, setting, scenario.name, adapt, result, seed);
  if (!f) throw Error("cannot write " + output);
  std::printf("online adaptation through ROS %s %s, adaptation %s: %s (%.1f min)\n", hand.name.c_str(),
              scenario.name.c_str(), adapt ? "on" : "off", plan::describeOnlineStudy(result, fault_after).c_str(),
              std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count() / 60);
  ROS_INFO("online_adaptation_study: run %s written to %s", key.c_str(), output.c_str());
  return 0;
}

}  // namespace

int main(int argc, char** argv) {
  ros::init(argc, argv, "online_adaptation_study");
  ros::NodeHandle nh, pnh("~");
  ros::AsyncSpinner spinner(1);
  spinner.start();
  int rc = 1;
  try {
    rc = run(nh, pnh);
  } catch (const std::exception& e) {
    ROS_ERROR("online_adaptation_study: %s", e.what());
    std::fprintf(stderr, "online_adaptation_study: error: %s\n", e.what());
  }
  ros::shutdown();
  return rc;
}
