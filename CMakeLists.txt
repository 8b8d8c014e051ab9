cmake_minimum_required(VERSION 3.16)
project(modex)

set(CMAKE_CXX_STANDARD 17)
set(CMAKE_CXX_STANDARD_REQUIRED ON)
if(NOT CMAKE_BUILD_TYPE)
  set(CMAKE_BUILD_TYPE Release)
endif()

find_package(catkin REQUIRED COMPONENTS
  roscpp message_generation std_msgs std_srvs sensor_msgs geometry_msgs
  visualization_msgs rosgraph_msgs tf2_ros rosbag diagnostic_msgs diagnostic_updater
  cv_bridge image_transport)
find_package(mujoco REQUIRED)
find_package(Torch REQUIRED)
find_package(nlohmann_json REQUIRED)
find_package(Eigen3 REQUIRED)
find_package(yaml-cpp REQUIRED)
find_package(urdfdom REQUIRED)
find_package(OpenCV REQUIRED COMPONENTS core imgproc)
find_package(apriltag REQUIRED)
find_package(CURL REQUIRED)
find_package(PkgConfig REQUIRED)
pkg_check_modules(SECCOMP REQUIRED IMPORTED_TARGET libseccomp)  # the cost sandbox's system-call filter

add_message_files(FILES HandState.msg HandCommand.msg Transition.msg TrainProgress.msg ObjectState.msg
  InHandObjectState.msg AdaptationStatus.msg RealtimeStatus.msg)
add_service_files(FILES GetHandInfo.srv ResetHand.srv StepHand.srv SetActuatorFault.srv
  TrainModel.srv FineTuneModel.srv PlanReach.srv Reach.srv Gesture.srv SetInHandGoal.srv Reorient.srv Rotate.srv)
generate_messages(DEPENDENCIES std_msgs geometry_msgs)

catkin_package(
  INCLUDE_DIRS include
  LIBRARIES modex_core modex_learn modex_plan modex_rl modex_gesture modex_xhand modex_vision modex_render modex_ros
  CATKIN_DEPENDS message_runtime roscpp std_msgs std_srvs sensor_msgs geometry_msgs
                 visualization_msgs rosgraph_msgs tf2_ros rosbag diagnostic_msgs diagnostic_updater
                 cv_bridge image_transport)

# --- core: plain C++17, no ROS header (hand descriptions, MuJoCo, kinematics) ---
add_library(modex_core
  src/core/hand_description.cpp
  src/core/sim_hand.cpp
  src/core/urdf_kinematics.cpp
  src/core/random_drive.cpp
  src/core/dataset.cpp
  src/core/explore.cpp
  src/core/input_checks.cpp)
target_include_directories(modex_core PUBLIC include ${EIGEN3_INCLUDE_DIR} ${urdfdom_INCLUDE_DIRS})
target_link_libraries(modex_core PUBLIC mujoco::mujoco yaml-cpp ${urdfdom_LIBRARIES})
target_compile_definitions(modex_core PRIVATE MODEX_SOURCE_DIR="${PROJECT_SOURCE_DIR}")
target_compile_options(modex_core PRIVATE -Wall -Wextra)
# in-hand reorientation (issue 14): scenes and environment
target_sources(modex_core PRIVATE src/core/inhand.cpp)
# the in-hand scene behind the hand interface (sim_hand_node ~scene)
target_sources(modex_core PRIVATE src/core/inhand_sim.cpp)
# the XHAND with the paper's real-world objects (issue 15: sim_hand_node ~scene cube|orange|cylinder)
target_sources(modex_core PRIVATE src/core/object_scene.cpp)
# where an in-hand state's parts lie per hand, and the XHAND's rotation task (issue 15)
target_sources(modex_core PRIVATE src/core/inhand_layout.cpp src/core/rotation_task.cpp)
# the rotation explored from the ground truth in richer object states (modex eval rotate-predict)
target_sources(modex_core PRIVATE src/core/rotation_data.cpp)
# the one limit on thread counts (issue 18's bad input)
target_sources(modex_core PRIVATE src/core/threads.cpp)

# --- learning: the networks (libtorch). Few translation units include torch: they build slowly ---
add_library(modex_learn
  src/learn/internal_model.cpp
  src/learn/trainer.cpp
  src/learn/inhand_model.cpp)
target_include_directories(modex_learn PUBLIC include)
target_link_libraries(modex_learn PUBLIC modex_core ${TORCH_LIBRARIES} nlohmann_json::nlohmann_json ${CMAKE_DL_LIBS})
target_compile_options(modex_learn PRIVATE -Wall)

# --- planning: dynamics, costs, optimisers (CEM with the inverse model's prior, RS, BGD), MPC ---
add_library(modex_plan
  src/plan/parallel.cpp
  src/plan/dense_stack.cpp
  src/plan/planner.cpp
  src/plan/sim_dynamics.cpp
  src/plan/reach_planner.cpp
  src/plan/reach_eval.cpp
  src/plan/inhand_planner.cpp
  src/plan/inhand_study.cpp
  src/plan/adaptation_study.cpp
  src/plan/online_adaptation.cpp
  src/plan/online_study.cpp
  src/plan/realtime_mpc.cpp)
target_include_directories(modex_plan PUBLIC include)
target_link_libraries(modex_plan PUBLIC modex_learn ${CMAKE_DL_LIBS})
target_compile_options(modex_plan PRIVATE -Wall)

# --- model-free baselines (issue 17): SAC on libtorch, the reach task as an RL environment, policy files ---
add_library(modex_rl
  src/rl/sac.cpp
  src/rl/sac_run.cpp
  src/rl/reach_task.cpp
  src/rl/policy_file.cpp
  src/rl/synergies.cpp
  src/rl/inhand_task.cpp)
target_include_directories(modex_rl PUBLIC include)
target_link_libraries(modex_rl PUBLIC modex_plan)
target_compile_options(modex_rl PRIVATE -Wall)

# --- ROS side: message conversions and bag I/O, shared by the nodes and the tool ---
add_library(modex_ros src/nodes/ros_conversions.cpp src/ros_io/transition_bag.cpp)
target_include_directories(modex_ros PUBLIC include ${catkin_INCLUDE_DIRS})
target_link_libraries(modex_ros modex_core ${catkin_LIBRARIES})
add_dependencies(modex_ros ${PROJECT_NAME}_generate_messages_cpp)

# --- xhand: the real hand's protocol, transports and device emulator (no ROS) ---
add_library(modex_xhand
  src/xhand/protocol.cpp
  src/xhand/serial_transport.cpp
  src/xhand/serial_baud.cpp
  src/xhand/can_transport.cpp
  src/xhand/bridge.cpp
  src/xhand/emulator.cpp)
target_include_directories(modex_xhand PUBLIC include)
target_link_libraries(modex_xhand PUBLIC modex_core util)
target_compile_options(modex_xhand PRIVATE -Wall -Wextra)
add_executable(xhand_bench src/xhand/xhand_bench.cpp)
target_link_libraries(xhand_bench modex_xhand pthread)

# --- vision: AprilTag detection and object pose (no ROS) ---
find_package(OpenCV REQUIRED COMPONENTS core imgproc calib3d)  # calib3d: undistortion and PnP
add_library(modex_vision
  src/vision/config.cpp
  src/vision/detector.cpp
  src/vision/tracker.cpp
  src/vision/render.cpp)
target_include_directories(modex_vision PUBLIC include ${EIGEN3_INCLUDE_DIR})
target_link_libraries(modex_vision PUBLIC opencv_core opencv_imgproc opencv_calib3d apriltag::apriltag yaml-cpp)
target_compile_options(modex_vision PRIVATE -Wall -Wextra)
# frames per second of the tracker on synthetic images: `rosrun modex tag_bench`
add_executable(tag_bench src/tools/tag_bench.cpp)
target_link_libraries(tag_bench modex_vision)

# --- render: MuJoCo 2.2's offscreen renderer on a headless EGL context (Mesa), no ROS ---
pkg_check_modules(EGL REQUIRED IMPORTED_TARGET egl)  # libegl-dev; Mesa's drivers: libgl1-mesa-dri
add_library(modex_render src/render/gl_context.cpp src/render/scene_camera.cpp)
target_include_directories(modex_render PUBLIC include)
target_link_libraries(modex_render PUBLIC modex_core modex_vision PkgConfig::EGL)
target_compile_options(modex_render PRIVATE -Wall -Wextra)

# --- gesture: LLM client, cost-function compiler and checker (libtorch, no ROS) ---
add_library(modex_gesture
  src/gesture/cost_source.cpp
  src/gesture/conventions.cpp
  src/gesture/library.cpp
  src/gesture/prompt.cpp
  src/gesture/check.cpp
  src/gesture/llm_client.cpp
  src/gesture/script_cost.cpp
  src/gesture/cost_sandbox.cpp
  src/gesture/gesture_planner.cpp)
target_include_directories(modex_gesture PUBLIC include)
target_link_libraries(modex_gesture PUBLIC modex_plan CURL::libcurl yaml-cpp)
target_compile_options(modex_gesture PRIVATE -Wall)
# the helper process that compiles and runs untrusted cost functions (limits + seccomp)
add_executable(modex_cost_sandbox src/gesture/cost_sandbox_main.cpp)
target_link_libraries(modex_cost_sandbox ${TORCH_LIBRARIES} PkgConfig::SECCOMP)
target_compile_options(modex_cost_sandbox PRIVATE -Wall)
target_compile_definitions(modex_gesture PRIVATE MODEX_COST_SANDBOX_PATH="$<TARGET_FILE:modex_cost_sandbox>")
add_dependencies(modex_gesture modex_cost_sandbox)

# --- the command-line tool: `rosrun modex modex <subcommand>`, no ROS master needed ---
add_executable(modex_cli src/tools/modex_cli.cpp src/tools/bench_sim.cpp src/tools/cmd_learn.cpp src/tools/cmd_inhand.cpp src/tools/cmd_adaptation.cpp
  src/tools/cmd_online_adaptation.cpp
  src/tools/cmd_realtime.cpp src/tools/cmd_rotate.cpp
  src/tools/cmd_plan.cpp src/tools/cmd_eval.cpp src/tools/cmd_gesture.cpp src/tools/cmd_rl.cpp)
set_target_properties(modex_cli PROPERTIES OUTPUT_NAME modex)
target_link_libraries(modex_cli modex_ros modex_plan modex_rl modex_gesture modex_render)

foreach(node sim_hand_node random_driver_node explorer_node transition_markers_node)
  add_executable(${node} src/nodes/${node}.cpp)
  target_link_libraries(${node} modex_ros)
endforeach()
foreach(node xhand_bridge_node xhand_emulator_node)
  add_executable(${node} src/nodes/${node}.cpp)
  target_link_libraries(${node} modex_ros modex_xhand)
  add_dependencies(${node} ${PROJECT_NAME}_generate_messages_cpp)
endforeach()
add_executable(tag_tracker_node src/nodes/tag_tracker_node.cpp)
target_link_libraries(tag_tracker_node modex_vision ${catkin_LIBRARIES})
target_include_directories(tag_tracker_node PRIVATE ${catkin_INCLUDE_DIRS})
add_dependencies(tag_tracker_node ${PROJECT_NAME}_generate_messages_cpp)
target_compile_definitions(tag_tracker_node PRIVATE MODEX_SOURCE_DIR="${PROJECT_SOURCE_DIR}")
add_executable(sim_camera_node src/nodes/sim_camera_node.cpp)
target_link_libraries(sim_camera_node modex_render ${catkin_LIBRARIES})
target_include_directories(sim_camera_node PRIVATE ${catkin_INCLUDE_DIRS})
add_executable(trainer_node src/nodes/trainer_node.cpp)
target_link_libraries(trainer_node modex_ros modex_learn)
add_executable(planner_node src/nodes/planner_node.cpp src/nodes/reorient_service.cpp src/nodes/rotate_service.cpp
  src/nodes/adaptation_monitor.cpp)
target_link_libraries(planner_node modex_ros modex_plan modex_gesture)
# the paper's real-world in-hand experiment, rehearsed through the nodes (real_inhand.launch)
add_executable(real_inhand_rehearsal_node src/nodes/real_inhand_rehearsal_node.cpp)
target_link_libraries(real_inhand_rehearsal_node modex_ros)
add_dependencies(real_inhand_rehearsal_node ${PROJECT_NAME}_generate_messages_cpp)
add_executable(rotate_latency_bench src/nodes/rotate_latency_bench.cpp)
target_link_libraries(rotate_latency_bench ${catkin_LIBRARIES})
target_include_directories(rotate_latency_bench PRIVATE ${catkin_INCLUDE_DIRS})
add_dependencies(rotate_latency_bench ${PROJECT_NAME}_generate_messages_cpp)
# drives planner_node and sim_hand_node through the online adaptation study (adaptation_online.launch)
add_executable(online_adaptation_study_node src/nodes/online_adaptation_study_node.cpp)
target_link_libraries(online_adaptation_study_node modex_ros modex_plan)

if(CATKIN_ENABLE_TESTING)
  find_package(rostest REQUIRED)
  catkin_add_gtest(test_hand_models test/test_hand_models.cpp)
  target_link_libraries(test_hand_models modex_core gtest_main)
  catkin_add_gtest(test_sim_hand test/test_sim_hand.cpp)
  target_link_libraries(test_sim_hand modex_core gtest_main)
  # in-hand reorientation (issue 14)
  catkin_add_gtest(test_inhand test/test_inhand.cpp)
  target_link_libraries(test_inhand modex_core gtest_main)
  catkin_add_gtest(test_inhand_sim test/test_inhand_sim.cpp)
  target_link_libraries(test_inhand_sim modex_core gtest_main)
  catkin_add_gtest(test_learn test/test_learn.cpp)
  target_link_libraries(test_learn modex_learn modex_ros gtest_main)
  target_compile_definitions(test_learn PRIVATE MODEX_CLI="$<TARGET_FILE:modex_cli>")
  add_dependencies(test_learn modex_cli)
  catkin_add_gtest(test_inhand_learn test/test_inhand_learn.cpp)
  target_link_libraries(test_inhand_learn modex_plan gtest_main)
  target_compile_definitions(test_inhand_learn PRIVATE MODEX_CLI="$<TARGET_FILE:modex_cli>")
  add_dependencies(test_inhand_learn modex_cli)
  catkin_add_gtest(test_adaptation test/test_adaptation.cpp)
  target_link_libraries(test_adaptation modex_plan gtest_main)
  catkin_add_gtest(test_online_adaptation test/test_online_adaptation.cpp)
  target_link_libraries(test_online_adaptation modex_plan gtest_main)
  catkin_add_gtest(test_realtime_mpc test/test_realtime_mpc.cpp)
  target_link_libraries(test_realtime_mpc modex_plan gtest_main)
  catkin_add_gtest(test_rl test/test_rl.cpp)
  target_link_libraries(test_rl modex_rl gtest_main)
  # studies on a cluster: a single-node Slurm brought up by the test (skipped without slurm-wlm)
  catkin_add_gtest(test_slurm test/test_slurm.cpp TIMEOUT 300)
  target_link_libraries(test_slurm gtest_main)
  target_compile_definitions(test_slurm PRIVATE MODEX_SOURCE_DIR="${PROJECT_SOURCE_DIR}"
                             MODEX_CLI_PATH="$<TARGET_FILE:modex_cli>")
  add_dependencies(test_slurm modex_cli)
  catkin_add_gtest(test_plan test/test_plan.cpp)
  target_link_libraries(test_plan modex_plan gtest_main)
  target_compile_definitions(test_plan PRIVATE MODEX_CLI="$<TARGET_FILE:modex_cli>")
  add_dependencies(test_plan modex_cli)
  # xhand tests
  catkin_add_gtest(test_xhand test/test_xhand.cpp)
  target_link_libraries(test_xhand modex_xhand gtest_main pthread)
  add_rostest_gtest(test_xhand_bridge test/xhand_bridge.test test/test_xhand_bridge.cpp)
  target_link_libraries(test_xhand_bridge modex_ros modex_xhand ${GTEST_LIBRARIES})
  add_dependencies(test_xhand_bridge xhand_bridge_node xhand_emulator_node)

  # vision tests
  catkin_add_gtest(test_object_scene test/test_object_scene.cpp)
  target_link_libraries(test_object_scene modex_render gtest_main)
  add_rostest_gtest(test_sim_camera_node test/sim_camera.test test/test_sim_camera_node.cpp)
  target_link_libraries(test_sim_camera_node ${catkin_LIBRARIES} ${GTEST_LIBRARIES})
  target_include_directories(test_sim_camera_node PRIVATE ${catkin_INCLUDE_DIRS} ${EIGEN3_INCLUDE_DIR})
  add_dependencies(test_sim_camera_node ${PROJECT_NAME}_generate_messages_cpp sim_hand_node sim_camera_node tag_tracker_node)
  catkin_add_gtest(test_vision test/test_vision.cpp)
  target_link_libraries(test_vision modex_vision gtest_main)
  target_compile_definitions(test_vision PRIVATE MODEX_SOURCE_DIR="${PROJECT_SOURCE_DIR}")
  add_rostest_gtest(test_tag_tracker test/tag_tracker.test test/test_tag_tracker.cpp)
  target_link_libraries(test_tag_tracker modex_vision ${catkin_LIBRARIES} ${GTEST_LIBRARIES})
  target_include_directories(test_tag_tracker PRIVATE ${catkin_INCLUDE_DIRS})
  add_dependencies(test_tag_tracker ${PROJECT_NAME}_generate_messages_cpp tag_tracker_node)

  # gesture tests
  catkin_add_gtest(test_gesture_source test/test_gesture_source.cpp)
  target_link_libraries(test_gesture_source modex_gesture gtest_main)
  catkin_add_gtest(test_cost_sandbox test/test_cost_sandbox.cpp)
  target_link_libraries(test_cost_sandbox modex_gesture gtest_main)
  add_dependencies(test_cost_sandbox modex_cost_sandbox)
  catkin_add_gtest(test_gesture test/test_gesture.cpp)
  target_link_libraries(test_gesture modex_gesture gtest_main)

  add_rostest_gtest(test_sim_hand_node test/sim_hand_node.test test/test_sim_hand_node.cpp)
  target_link_libraries(test_sim_hand_node modex_ros ${GTEST_LIBRARIES})
  # the in-hand scene through ROS (issue 14 item 5)
  add_rostest_gtest(test_inhand_sim_node test/inhand_sim.test test/test_inhand_sim_node.cpp)
  target_link_libraries(test_inhand_sim_node modex_ros ${GTEST_LIBRARIES})
  add_dependencies(test_inhand_sim_node sim_hand_node)
  target_compile_definitions(test_inhand_sim_node PRIVATE SIM_HAND_NODE="$<TARGET_FILE:sim_hand_node>")
  catkin_add_gtest(test_rotation_task test/test_rotation_task.cpp)
  target_link_libraries(test_rotation_task modex_plan gtest_main)
  # the XHAND rotation through ROS (issue 15): ~rotate, and the rehearsal driver with tiny budgets
  add_rostest_gtest(test_real_inhand test/real_inhand_rotate.test test/test_real_inhand.cpp)
  target_link_libraries(test_real_inhand modex_ros ${GTEST_LIBRARIES})
  add_dependencies(test_real_inhand sim_hand_node sim_camera_node tag_tracker_node planner_node trainer_node
    real_inhand_rehearsal_node xhand_emulator_node xhand_bridge_node)
  add_rostest(test/real_inhand_rehearsal.test DEPENDENCIES test_real_inhand)
  add_rostest(test/real_inhand_wire_fault.test DEPENDENCIES test_real_inhand)
  add_rostest(test/real_inhand_resume.test DEPENDENCIES test_real_inhand)
  add_rostest_gtest(test_inhand_reorient test/inhand_reorient.test test/test_inhand_reorient.cpp)
  target_link_libraries(test_inhand_reorient modex_ros modex_plan ${GTEST_LIBRARIES})
  add_dependencies(test_inhand_reorient sim_hand_node planner_node trainer_node)
  add_rostest_gtest(test_planner_node test/planner_node.test test/test_planner_node.cpp)
  target_link_libraries(test_planner_node modex_ros modex_plan modex_gesture ${GTEST_LIBRARIES})
  add_rostest_gtest(test_online_adaptation_node test/online_adaptation.test test/test_online_adaptation_node.cpp)
  target_link_libraries(test_online_adaptation_node modex_ros modex_plan ${GTEST_LIBRARIES})
  add_rostest_gtest(test_online_adaptation_study_node test/online_adaptation_study.test
    test/test_online_adaptation_study_node.cpp)
  target_link_libraries(test_online_adaptation_study_node modex_ros modex_plan ${GTEST_LIBRARIES})
  add_dependencies(test_online_adaptation_study_node online_adaptation_study_node sim_hand_node planner_node)
  target_compile_definitions(test_online_adaptation_study_node PRIVATE
    STUDY_NODE="$<TARGET_FILE:online_adaptation_study_node>")
  add_rostest_gtest(test_realtime_planner_node test/realtime_planner.test test/test_realtime_planner_node.cpp)
  target_link_libraries(test_realtime_planner_node modex_ros modex_plan ${GTEST_LIBRARIES})
  add_rostest_gtest(test_pipeline test/pipeline.test test/test_pipeline.cpp)
  target_link_libraries(test_pipeline modex_ros modex_learn ${GTEST_LIBRARIES})
  # every service of the sim hand, trainer and planner under generated bad requests
  add_rostest_gtest(test_robustness test/robustness.test test/test_robustness.cpp)
  target_link_libraries(test_robustness modex_ros modex_learn ${GTEST_LIBRARIES})
  add_dependencies(test_robustness sim_hand_node trainer_node planner_node)
endif()

# --- install space (`catkin_make install`): libraries, executables, headers, launch and data files.
# A new library or executable needs adding here too (catkin_lint reports one that is missing).
install(TARGETS modex_core modex_learn modex_plan modex_ros modex_xhand modex_vision modex_gesture
  ARCHIVE DESTINATION ${CATKIN_PACKAGE_LIB_DESTINATION}
  LIBRARY DESTINATION ${CATKIN_PACKAGE_LIB_DESTINATION}
  RUNTIME DESTINATION ${CATKIN_GLOBAL_BIN_DESTINATION})
install(TARGETS modex_cli xhand_bench tag_bench
  sim_hand_node random_driver_node explorer_node transition_markers_node
  xhand_bridge_node xhand_emulator_node tag_tracker_node trainer_node planner_node modex_cost_sandbox
  online_adaptation_study_node
  RUNTIME DESTINATION ${CATKIN_PACKAGE_BIN_DESTINATION})
install(DIRECTORY include/${PROJECT_NAME}/ DESTINATION ${CATKIN_PACKAGE_INCLUDE_DESTINATION})
install(DIRECTORY launch config models DESTINATION ${CATKIN_PACKAGE_SHARE_DESTINATION})
