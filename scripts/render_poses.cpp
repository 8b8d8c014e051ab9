// Renders hand poses saved by `modex gesture --save-poses` or `modex reach --save-poses`
// offscreen (MuJoCo 2.2 on modex_render's EGL context, Mesa's software renderer) to
// labelled PPM files, for the pictures in docs/gestures.md and docs/results.md.
// Built and run by scripts/render_gestures.sh and scripts/render_reach.sh; not a package target.
//   render_poses gestures POSES.json OUT_PREFIX [azimuth elevation distance]
//   render_poses reach POSES.json OUT_PREFIX [azimuth elevation distance]
// reach: for the first episode, the start pose and the final pose, each with the target
// fingertips drawn as yellow spheres.
#include <mujoco/mujoco.h>

#include <Eigen/Core>
#include <cstdio>
#include <fstream>
#include <memory>
#include <nlohmann/json.hpp>
#include <string>
#include <vector>

#include "modex/core/error.h"
#include "modex/core/hand_description.h"
#include "modex/core/sim_hand.h"
#include "modex/render/gl_context.h"

namespace {

constexpr int kWidth = 480, kHeight = 360;

struct View {
  double azimuth = 150, elevation = -25, distance = 0.0;  // 0: from the hand's size
};

class Renderer {
 public:
  Renderer(const mjModel* m, View view) : m_(m), view_(view) {
    mjv_defaultScene(&scn_);
    mjv_defaultOption(&opt_);
    mjv_defaultCamera(&cam_);
    mjr_defaultContext(&con_);
    mjv_makeScene(m, &scn_, 4000);
    mjr_makeContext(m, &con_, mjFONTSCALE_100);
    mjr_setBuffer(mjFB_OFFSCREEN, &con_);
    if (con_.offWidth < kWidth || con_.offHeight < kHeight) {
      throw modex::Error("the model's offscreen buffer is " + std::to_string(con_.offWidth) + "x" +
                         std::to_string(con_.offHeight) + ", smaller than the picture");
    }
  }
  ~Renderer() {
    mjr_freeContext(&con_);
    mjv_freeScene(&scn_);
  }

  // Looks at `centre` (world) and draws the scene of `d` with `spheres` (world, rgba) and a label.
  void render(const mjData* d, const Eigen::Vector3d& centre, double size,
              const std::vector<std::pair<Eigen::Vector3d, Eigen::Vector4f>>& spheres, const std::string& label,
              const std::string& path) {
    cam_.type = mjCAMERA_FREE;
    for (int k = 0; k < 3; ++k) cam_.lookat[k] = centre[k];
    cam_.distance = view_.distance > 0 ? view_.distance : 2.8 * size;
    cam_.azimuth = view_.azimuth;
    cam_.elevation = view_.elevation;
    mjv_updateScene(m_, const_cast<mjData*>(d), &opt_, nullptr, &cam_, mjCAT_ALL, &scn_);
    for (const auto& [p, rgba] : spheres) {
      if (scn_.ngeom >= scn_.maxgeom) break;
      const mjtNum sz[3] = {0.008, 0.008, 0.008}, pos[3] = {p.x(), p.y(), p.z()};
      const mjtNum mat[9] = {1, 0, 0, 0, 1, 0, 0, 0, 1};
      mjvGeom* g = scn_.geoms + scn_.ngeom++;
      mjv_initGeom(g, mjGEOM_SPHERE, sz, pos, mat, rgba.data());
      g->category = mjCAT_DECOR;
    }
    const mjrRect vp = {0, 0, kWidth, kHeight};
    mjr_render(vp, &scn_, &con_);
    mjr_overlay(mjFONT_BIG, mjGRID_TOPLEFT, vp, label.c_str(), nullptr, &con_);
    std::vector<unsigned char> rgb(3 * kWidth * kHeight);
    mjr_readPixels(rgb.data(), nullptr, vp, &con_);
    FILE* f = std::fopen(path.c_str(), "wb");
    if (!f) throw modex::Error("cannot write " + path);
    std::fprintf(f, "P6\n%d %d\n255\n", kWidth, kHeight);
    for (int y = kHeight - 1; y >= 0; --y) std::fwrite(&rgb[3 * kWidth * y], 1, 3 * kWidth, f);  // GL rows bottom-up
    std::fclose(f);
    std::printf("%s\n", path.c_str());
  }

 private:
  const mjModel* m_;
  View view_;
  mjvScene scn_;
  mjvOption opt_;
  mjvCamera cam_;
  mjrContext con_;
};

void setPose(const mjModel* m, mjData* d, const std::vector<double>& qpos) {
  if (static_cast<int>(qpos.size()) != m->nq) {
    throw modex::Error("a pose of " + std::to_string(qpos.size()) + " values for a model of nq " + std::to_string(m->nq));
  }
  mj_resetData(m, d);
  for (int i = 0; i < m->nq; ++i) d->qpos[i] = qpos[i];
  mj_forward(m, d);
}

// Fingertip positions given in the hand frame (the state's frame), in the world.
std::vector<Eigen::Vector3d> toWorld(const mjModel* m, const mjData* d, const std::string& frame,
                                     const std::vector<double>& tips) {
  const int body = mj_name2id(m, mjOBJ_BODY, frame.c_str());
  if (body < 0) throw modex::Error("the model has no body '" + frame + "' (the state's frame)");
  const Eigen::Map<const Eigen::Matrix<mjtNum, 3, 3, Eigen::RowMajor>> R(d->xmat + 9 * body);
  const Eigen::Map<const Eigen::Matrix<mjtNum, 3, 1>> t(d->xpos + 3 * body);
  std::vector<Eigen::Vector3d> out;
  for (size_t i = 0; i + 2 < tips.size(); i += 3) out.push_back(R * Eigen::Vector3d(tips[i], tips[i + 1], tips[i + 2]) + t);
  return out;
}

// The centre and size of the view: the fingers, i.e. each fingertip site and the bodies of
// its finger (four links up the tree, short of the world), in the world.
void fingerBounds(const modex::SimHand& hand, Eigen::Vector3d* lo, Eigen::Vector3d* hi) {
  const mjModel* m = hand.model().mj();
  const mjData* d = hand.mjdata();
  std::vector<Eigen::Vector3d> points;
  for (const auto& name : hand.description().fingertips) {
    const int s = mj_name2id(m, mjOBJ_SITE, name.c_str());
    if (s < 0) continue;
    points.emplace_back(d->site_xpos[3 * s], d->site_xpos[3 * s + 1], d->site_xpos[3 * s + 2]);
    for (int b = m->site_bodyid[s], up = 0; b > 0 && up < 4; b = m->body_parentid[b], ++up) {
      points.emplace_back(d->xpos[3 * b], d->xpos[3 * b + 1], d->xpos[3 * b + 2]);
    }
  }
  for (const auto& p : points) {
    *lo = lo->cwiseMin(p);
    *hi = hi->cwiseMax(p);
  }
}

std::pair<Eigen::Vector3d, double> framing(const Eigen::Vector3d& lo, const Eigen::Vector3d& hi) {
  return {0.5 * (lo + hi), std::max(0.05, 0.5 * (hi - lo).norm())};
}

std::pair<Eigen::Vector3d, double> framing(const modex::SimHand& hand) {
  Eigen::Vector3d lo = Eigen::Vector3d::Constant(1e9), hi = Eigen::Vector3d::Constant(-1e9);
  fingerBounds(hand, &lo, &hi);
  return framing(lo, hi);
}

}  // namespace

int main(int argc, char** argv) {
  if (argc != 4 && argc != 7) {
    std::fprintf(stderr, "usage: render_poses gestures|reach POSES.json OUT_PREFIX [azimuth elevation distance]\n");
    return 2;
  }
  try {
    const std::string what = argv[1];
    std::ifstream in(argv[2]);
    if (!in) throw modex::Error(std::string("cannot read ") + argv[2]);
    const nlohmann::json poses = nlohmann::json::parse(in);
    View view;
    if (argc == 7) view = {std::stod(argv[4]), std::stod(argv[5]), std::stod(argv[6])};
    const std::string prefix = argv[3];
    modex::render::GlContext gl;
    const auto model = modex::SimModel::load(modex::loadHand(poses.at("hand").get<std::string>()));
    modex::SimHand hand(model);
    hand.reset(0);
    const mjModel* m = hand.model().mj();
    mjData* d = hand.mjdata();
    Renderer renderer(m, view);
    if (what == "gestures") {
      // one framing for the whole grid: every pose's fingers in view
      Eigen::Vector3d lo = Eigen::Vector3d::Constant(1e9), hi = Eigen::Vector3d::Constant(-1e9);
      for (const auto& g : poses.at("gestures")) {
        setPose(m, d, g.at("qpos").get<std::vector<double>>());
        fingerBounds(hand, &lo, &hi);
      }
      const auto [centre, size] = framing(lo, hi);
      for (const auto& g : poses.at("gestures")) {
        setPose(m, d, g.at("qpos").get<std::vector<double>>());
        const std::string name = g.at("name").get<std::string>();
        const std::string label = name + (g.value("checked", false) ? (g.value("passed", false) ? " (passed)"
                                                                                                 : " (failed)")
                                                                    : "");
        renderer.render(d, centre, size, {}, label, prefix + name + ".ppm");
      }
    } else if (what == "reach") {
      const auto& ep = poses.at("episodes").at(0);
      const std::string frame = poses.at("frame").get<std::string>();
      const std::vector<double> target = ep.at("target").get<std::vector<double>>();
      const Eigen::Vector4f yellow(1.0f, 0.85f, 0.0f, 0.9f);  // the targets: yellow (the tip sites are red)
      Eigen::Vector3d lo = Eigen::Vector3d::Constant(1e9), hi = Eigen::Vector3d::Constant(-1e9);
      setPose(m, d, ep.at("final_qpos").get<std::vector<double>>());
      fingerBounds(hand, &lo, &hi);
      setPose(m, d, ep.at("start_qpos").get<std::vector<double>>());
      fingerBounds(hand, &lo, &hi);
      const auto [centre, size] = framing(lo, hi);
      std::vector<std::pair<Eigen::Vector3d, Eigen::Vector4f>> marks;
      for (const auto& p : toWorld(m, d, frame, target)) marks.emplace_back(p, yellow);
      renderer.render(d, centre, size, marks, "start; yellow: the target tips", prefix + "start.ppm");
      setPose(m, d, ep.at("final_qpos").get<std::vector<double>>());
      // the hand frame may move (a wrist): the target is where it is in the hand frame now
      marks.clear();
      for (const auto& p : toWorld(m, d, frame, target)) marks.emplace_back(p, yellow);
      char label[160];
      std::snprintf(label, sizeof(label), "%s, %d step%s: %.2f cm%s", ep.at("method").get<std::string>().c_str(),
                    ep.at("steps").get<int>(), ep.at("steps").get<int>() == 1 ? "" : "s",
                    ep.at("error_cm").get<double>(), ep.at("success").get<bool>() ? " (success)" : "");
      renderer.render(d, centre, size, marks, label, prefix + "final.ppm");
    } else {
      throw modex::Error("the first argument is gestures or reach, not '" + what + "'");
    }
  } catch (const std::exception& e) {
    std::fprintf(stderr, "render_poses: %s\n", e.what());
    return 1;
  }
  return 0;
}
