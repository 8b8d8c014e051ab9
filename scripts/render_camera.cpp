// The simulated camera's view (modex::render::SceneCamera, the default D415-like
// placement above the upturned XHAND) of each object scene after it has come to
// rest, with the tracker's detections drawn, and one with the middle finger
// curled over the cube's tag (then nothing is detected). PPM files, for
// docs/real_inhand.md. Built and run by scripts/render_camera.sh.
#include <opencv2/imgproc.hpp>

#include <cstdio>
#include <string>

#include "modex/core/error.h"
#include "modex/core/object_scene.h"
#include "modex/render/scene_camera.h"
#include "modex/vision/tracker.h"

using namespace modex;

static void writePpm(const cv::Mat& rgb, const std::string& path) {
  FILE* f = std::fopen(path.c_str(), "wb");
  if (!f) throw Error("cannot write " + path);
  std::fprintf(f, "P6\n%d %d\n255\n", rgb.cols, rgb.rows);
  for (int y = 0; y < rgb.rows; ++y) std::fwrite(rgb.ptr(y), 1, 3 * rgb.cols, f);
  std::fclose(f);
}

// Renders, tracks and draws what the tracker found; returns how many poses it gave.
static size_t shoot(const ObjectScene& scene, const std::string& out, const std::string& label, bool curl_middle) {
  mjModel* m = mj_copyModel(nullptr, scene.mj());
  mjData* d = mj_makeData(m);
  mj_copyData(d, m, scene.mjdata());
  if (curl_middle) {  // posed, not simulated: the finger over the tag
    for (const char* j : {"mid_1", "mid_2"}) d->qpos[m->jnt_qposadr[mj_name2id(m, mjOBJ_JOINT, j)]] = 1.57;
  }
  mj_forward(m, d);
  size_t found = 0;
  {
    const render::Intrinsics k;
    render::SceneCamera cam(m, k);
    cam.setPose(render::Placement{}.pose());
    cv::Mat rgb = cam.renderRgb(d), grey;
    cv::cvtColor(rgb, grey, cv::COLOR_RGB2GRAY);
    vision::TagTracker tracker(vision::loadTrackerConfig(defaultPackageRoot() + "/config/tags/objects.yaml"));
    const auto r = tracker.process(grey, vision::CameraModel::pinhole(k.width, k.height, k.fx, k.fy, k.cx, k.cy));
    for (const auto& det : r.detections) {
      for (int i = 0; i < 4; ++i) cv::line(rgb, det.corners[i], det.corners[(i + 1) % 4], cv::Scalar(0, 200, 0), 2);
    }
    found = r.poses.size();
    std::string text = label;
    for (const auto& p : r.poses) {
      char line[96];
      std::snprintf(line, sizeof(line), "  %s: yaw %.1f deg", p.name.c_str(), p.state.yaw * 180 / M_PI);
      text += line;
    }
    if (r.poses.empty()) text += "  tag lost";
    cv::putText(rgb, text, cv::Point(12, 30), cv::FONT_HERSHEY_SIMPLEX, 0.7, cv::Scalar(255, 255, 255), 2);
    writePpm(rgb, out);
  }
  mj_deleteData(d);
  mj_deleteModel(m);
  return found;
}

int main(int argc, char** argv) {
  if (argc != 2) {
    std::fprintf(stderr, "usage: render_camera OUT_PREFIX\n");
    return 2;
  }
  try {
    render::GlContext gl;
    std::printf("renderer: %s\n", gl.renderer().c_str());
    for (const std::string name : {"cube", "orange", "cylinder"}) {
      ObjectScene s(name);
      s.stepFrames(static_cast<int>(1.5 / s.timestep()));  // at rest in the palm
      std::printf("%s: %zu pose(s)\n", name.c_str(), shoot(s, std::string(argv[1]) + name + ".ppm", name, false));
      if (name == "cube") {
        std::printf("cube, middle finger over the tag: %zu pose(s)\n",
                    shoot(s, std::string(argv[1]) + "cube_occluded.ppm", "cube, finger over the tag", true));
      }
    }
  } catch (const std::exception& e) {
    std::fprintf(stderr, "render_camera: %s\n", e.what());
    return 1;
  }
  return 0;
}
