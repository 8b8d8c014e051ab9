// tag_bench: frames per second of the whole tracker (detection, undistortion,
// poses, state) on synthetic images, median over repeats.
//
//   tag_bench [--repeats N] [--frames N] [--threads N] [--family NAME]
//
// Each scene holds three tag36h11 tags (one single tag, a two-tag bundle)
// at 0.35-0.5 m, with noise, seen by a camera with a 69 degree horizontal
// field of view (a RealSense D415's colour camera).
#include <algorithm>
#include <chrono>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <string>
#include <vector>

#include "modex/core/error.h"
#include "modex/vision/render.h"
#include "modex/vision/tracker.h"

using namespace modex::vision;

int main(int argc, char** argv) {
  int repeats = 7, frames = 50, threads = 1;
  std::string family = "tag36h11";
  for (int i = 1; i < argc; ++i) {
    const std::string a = argv[i];
    auto next = [&]() -> const char* {
      if (i + 1 >= argc) {
        std::fprintf(stderr, "tag_bench: %s needs a value\n", a.c_str());
        std::exit(2);
      }
      return argv[++i];
    };
    if (a == "--repeats") repeats = std::atoi(next());
    else if (a == "--frames") frames = std::atoi(next());
    else if (a == "--threads") threads = std::atoi(next());
    else if (a == "--family") family = next();
    else {
      std::fprintf(stderr, "usage: tag_bench [--repeats N] [--frames N] [--threads N] [--family NAME]\n");
      return 2;
    }
  }
  if (repeats < 1 || frames < 1) {
    std::fprintf(stderr, "tag_bench: --repeats and --frames must be >= 1\n");
    return 2;
  }
  try {
    std::printf("tag_bench: family %s, %d thread(s), median of %d repeats of %d frames\n", family.c_str(), threads, repeats,
                frames);
    std::printf("%-10s %-11s %10s %12s %9s\n", "image", "decimation", "fps", "ms/frame", "poses");
    const std::vector<std::pair<int, int>> sizes{{640, 480}, {1280, 720}};
    for (const auto& [w, h] : sizes) {
      const double fx = w / (2 * std::tan(69.0 / 2 * M_PI / 180));
      CameraModel cam = CameraModel::pinhole(w, h, fx, fx, (w - 1) / 2.0, (h - 1) / 2.0);
      cam.D = {0.05, -0.1, 0.001, -0.001, 0.02};
      const std::vector<RenderedTag> scene{
          {family, 0, 0.04, facingPose({-0.08, 0.02, 0.40}, 0.3, 0.2)},
          {family, 1, 0.03, facingPose({0.06, -0.05, 0.35}, -0.5, 0, 0.3)},
          {family, 2, 0.03, facingPose({0.10, -0.05, 0.35}, -0.5, 0, 0.3)},
      };
      RenderOptions ro;
      ro.noise_sigma = 3;
      // a few different noise draws, cycled, so no frame is a cache replay of the last
      std::vector<cv::Mat> images;
      for (int k = 0; k < 4; ++k) {
        ro.seed = k + 1;
        images.push_back(renderTags(cam, scene, ro));
      }
      for (double dec : {1.0, 2.0}) {
        TrackerConfig cfg;
        cfg.detector.family = family;
        cfg.detector.decimation = dec;
        cfg.detector.threads = threads;
        cfg.tags = {{0, 0.04, "single"}};
        BundleSpec b;
        b.name = "pair";
        BundleTagSpec t1{1, 0.03, Eigen::Isometry3d::Identity()}, t2{2, 0.03, Eigen::Isometry3d::Identity()};
        t1.object_T_tag.translation() = Eigen::Vector3d(-0.02, 0, 0);
        t2.object_T_tag.translation() = Eigen::Vector3d(0.02, 0, 0);
        b.tags = {t1, t2};
        cfg.bundles = {b};
        TagTracker tracker(cfg);
        std::vector<double> fps;
        size_t poses = 0;
        for (int r = 0; r < repeats; ++r) {
          const auto t0 = std::chrono::steady_clock::now();
          for (int f = 0; f < frames; ++f) poses = tracker.process(images[f % images.size()], cam).poses.size();
          const double s = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
          fps.push_back(frames / s);
        }
        std::sort(fps.begin(), fps.end());
        const double med = fps[fps.size() / 2];
        std::printf("%4dx%-5d %-11.0f %10.1f %12.2f %7zu/2\n", w, h, dec, med, 1000.0 / med, poses);
      }
    }
  } catch (const modex::Error& e) {
    std::fprintf(stderr, "tag_bench: %s\n", e.what());
    return 1;
  }
  return 0;
}
