#include "modex/render/scene_camera.h"

#include <yaml-cpp/yaml.h>

#include <opencv2/imgproc.hpp>

#include <cmath>
#include <cstring>
#include <vector>

#include "modex/core/error.h"
#include "modex/vision/detector.h"

namespace modex::render {

std::string Intrinsics::problem() const {
  if (width < 8 || height < 8 || width > 4096 || height > 4096) {
    return "image size " + std::to_string(width) + "x" + std::to_string(height) + " is outside 8..4096";
  }
  if (!(std::isfinite(fx) && std::isfinite(fy) && std::isfinite(cx) && std::isfinite(cy))) return "K is not finite";
  if (!(fx > 0) || !(fy > 0)) return "fx and fy must be > 0";
  if (std::abs(fx - fy) > 1e-6 * fx) {
    return "fx (" + std::to_string(fx) + ") != fy (" + std::to_string(fy) + "): MuJoCo 2.2's renderer draws square pixels";
  }
  return "";
}

std::string Effects::problem() const {
  if (!(noise_sigma >= 0) || !std::isfinite(noise_sigma)) return "noise_sigma must be a finite number >= 0";
  if (!(blur_sigma >= 0) || !std::isfinite(blur_sigma) || blur_sigma > 50) return "blur_sigma must be in [0, 50] pixels";
  if (antialias_samples < 0 || antialias_samples > 16) return "antialias_samples must be in 0..16";
  return "";
}

int drawTagTextures(mjModel* m) {
  int drawn = 0;
  const std::string prefix = "apriltag_";
  for (int t = 0; t < m->ntex; ++t) {
    const char* n = mj_id2name(m, mjOBJ_TEXTURE, t);
    const std::string name = n ? n : "";
    if (name.rfind(prefix, 0) != 0) continue;
    const auto us = name.rfind('_');
    const std::string family = name.substr(prefix.size(), us - prefix.size());
    int id = -1;
    try {
      id = std::stoi(name.substr(us + 1));
    } catch (const std::exception&) {
      throw Error("texture '" + name + "': expected apriltag_<family>_<id>");
    }
    cv::Mat bits;
    try {
      bits = vision::tagBitmap(family, id);
    } catch (const Error& e) {
      throw Error("texture '" + name + "': " + e.what());
    }
    if (m->tex_type[t] != mjTEXTURE_2D) throw Error("texture '" + name + "' must be type=\"2d\"");
    const int w = m->tex_width[t], h = m->tex_height[t];
    cv::Mat tex;
    cv::resize(bits, tex, cv::Size(w, h), 0, 0, cv::INTER_NEAREST);  // sharp cell edges, as printed
    mjtByte* rgb = m->tex_rgb + m->tex_adr[t];
    for (int y = 0; y < h; ++y) {
      for (int x = 0; x < w; ++x) {
        // printed ink and paper, not pure 0/255
        const mjtByte v = tex.at<std::uint8_t>(y, x) ? 235 : 25;
        rgb[3 * (y * w + x)] = rgb[3 * (y * w + x) + 1] = rgb[3 * (y * w + x) + 2] = v;
      }
    }
    ++drawn;
  }
  return drawn;
}

Eigen::Isometry3d lookAt(const Eigen::Vector3d& eye, const Eigen::Vector3d& target, const Eigen::Vector3d& up) {
  const Eigen::Vector3d z = target - eye;
  if (!(z.norm() > 1e-9)) throw Error("camera: eye and target are the same point");
  const Eigen::Vector3d zn = z.normalized();
  const Eigen::Vector3d x = zn.cross(up);  // image right: view x up ... then y = z x x points down
  if (!(x.norm() > 1e-6)) throw Error("camera: the up direction is along the view");
  Eigen::Isometry3d T = Eigen::Isometry3d::Identity();
  T.linear().col(0) = x.normalized();
  T.linear().col(2) = zn;
  T.linear().col(1) = zn.cross(x.normalized());
  T.translation() = eye;
  return T;
}

Placement loadPlacement(const std::string& name_or_path, const std::string& package_root) {
  const bool is_path = name_or_path.find('/') != std::string::npos || name_or_path.size() > 5 &&
                       name_or_path.compare(name_or_path.size() - 5, 5, ".yaml") == 0;
  const std::string path = is_path ? name_or_path : package_root + "/config/cameras/" + name_or_path + ".yaml";
  YAML::Node root;
  try {
    root = YAML::LoadFile(path);
  } catch (const YAML::Exception& e) {
    throw Error("camera placement " + path + ": " + e.what() + (is_path ? "" : " (a name of config/cameras/, or a path)"));
  }
  Placement p;
  for (const auto& [key, value] : {std::pair<const char*, Eigen::Vector3d*>{"position", &p.eye},
                                   {"look_at", &p.target}, {"up", &p.up}}) {
    const YAML::Node n = root[key];
    if (!n) continue;
    try {
      if (!n.IsSequence() || n.size() != 3) throw YAML::Exception(YAML::Mark(), "not a list of 3");
      for (int i = 0; i < 3; ++i) (*value)[i] = n[i].as<double>();
    } catch (const YAML::Exception&) {
      throw Error("camera placement " + path + ": " + key + " must be a list of 3 numbers");
    }
    if (!value->allFinite()) throw Error("camera placement " + path + ": " + key + " must be finite");
  }
  try {
    p.pose();
  } catch (const Error& e) {
    throw Error("camera placement " + path + ": " + e.what());
  }
  return p;
}

SceneCamera::SceneCamera(const mjModel* scene, const Intrinsics& intrinsics, const Effects& effects)
    : intrinsics_(intrinsics), effects_(effects) {
  if (const std::string p = intrinsics.problem(); !p.empty()) throw Error("camera intrinsics: " + p);
  if (const std::string p = effects.problem(); !p.empty()) throw Error("camera effects: " + p);
  const mjModel* model = scene;
  if (intrinsics.width > model->vis.global.offwidth || intrinsics.height > model->vis.global.offheight) {
    throw Error("camera image " + std::to_string(intrinsics.width) + "x" + std::to_string(intrinsics.height) +
                " is larger than the scene's offscreen buffer " + std::to_string(model->vis.global.offwidth) + "x" +
                std::to_string(model->vis.global.offheight) + " (<visual><global offwidth offheight>)");
  }
  model_ = mj_copyModel(nullptr, scene);
  try {
    drawTagTextures(model_);
  } catch (...) {
    mj_deleteModel(model_);
    throw;
  }
  model_->vis.quality.offsamples = effects.antialias_samples;
  mjv_defaultScene(&scene_);
  mjv_defaultOption(&option_);
  mjv_defaultCamera(&camera_);
  mjr_defaultContext(&context_);
  mjv_makeScene(model_, &scene_, 2000);
  mjr_makeContext(model_, &context_, mjFONTSCALE_100);
  mjr_setBuffer(mjFB_OFFSCREEN, &context_);
  if (context_.currentBuffer != mjFB_OFFSCREEN) {
    mjr_freeContext(&context_);
    mjv_freeScene(&scene_);
    mj_deleteModel(model_);
    throw Error("camera: MuJoCo has no offscreen buffer on this OpenGL context");
  }
  for (int g = 0; g < mjNGROUP; ++g) option_.sitegroup[g] = 0;  // sites are markers for people, not seen
  // Shadow maps (4096 x 4096 by default) and reflections cost most of a frame in a
  // software rasteriser (163 ms -> see docs/real_inhand.md); the tag needs neither.
  scene_.flags[mjRND_SHADOW] = 0;
  scene_.flags[mjRND_REFLECTION] = 0;
  scene_.flags[mjRND_SKYBOX] = 0;
}

SceneCamera::~SceneCamera() {
  mjr_freeContext(&context_);
  mjv_freeScene(&scene_);
  mj_deleteModel(model_);
}

void SceneCamera::setPose(const Eigen::Isometry3d& T) {
  if (!T.matrix().allFinite()) throw Error("camera: the pose is not finite");
  pose_ = T;
}

cv::Mat SceneCamera::renderRgb(const mjData* d) {
  const Intrinsics& k = intrinsics_;
  mjv_updateScene(model_, const_cast<mjData*>(d), &option_, nullptr, &camera_, mjCAT_ALL, &scene_);
  // Our own projection in place of the free camera's: pose from setPose, the
  // frustum from K. On the near plane n, pixel u (centres at integers) spans
  // [u, u + 1] of the continuous image [0, width]: left = -(cx + 0.5) n / fx,
  // top = (cy + 0.5) n / fy, and width / fx wide.
  const float n = 0.01f, f = 10.0f;
  const float left = static_cast<float>(-(k.cx + 0.5) * n / k.fx);
  const float top = static_cast<float>((k.cy + 0.5) * n / k.fy);
  for (int e = 0; e < 2; ++e) {
    mjvGLCamera& c = scene_.camera[e];
    for (int i = 0; i < 3; ++i) {
      c.pos[i] = static_cast<float>(pose_.translation()[i]);
      c.forward[i] = static_cast<float>(pose_.linear()(i, 2));
      c.up[i] = static_cast<float>(-pose_.linear()(i, 1));  // optical y points down the image
    }
    c.frustum_near = n;
    c.frustum_far = f;
    c.frustum_center = static_cast<float>(left + 0.5 * k.width * n / k.fx);
    c.frustum_top = top;
    c.frustum_bottom = static_cast<float>(top - k.height * n / k.fy);
  }
  const mjrRect vp = {0, 0, k.width, k.height};
  mjr_render(vp, &scene_, &context_);
  std::vector<unsigned char> buf(3 * static_cast<size_t>(k.width) * k.height);
  mjr_readPixels(buf.data(), nullptr, vp, &context_);
  cv::Mat rgb(k.height, k.width, CV_8UC3);
  for (int y = 0; y < k.height; ++y) {  // GL rows are bottom-up
    std::memcpy(rgb.ptr(y), &buf[3 * static_cast<size_t>(k.width) * (k.height - 1 - y)], 3 * static_cast<size_t>(k.width));
  }
  if (effects_.blur_sigma > 0) cv::GaussianBlur(rgb, rgb, cv::Size(0, 0), effects_.blur_sigma);
  if (effects_.noise_sigma > 0) {
    cv::RNG rng(effects_.seed * 0x9E3779B97F4A7C15ULL + frames_);
    cv::Mat noise(rgb.size(), CV_32FC3);
    rng.fill(noise, cv::RNG::NORMAL, 0.0, effects_.noise_sigma);
    cv::Mat f32;
    rgb.convertTo(f32, CV_32FC3);
    f32 += noise;
    f32.convertTo(rgb, CV_8UC3);  // saturating
  }
  ++frames_;
  return rgb;
}

cv::Mat SceneCamera::renderGrey(const mjData* d) {
  cv::Mat grey;
  cv::cvtColor(renderRgb(d), grey, cv::COLOR_RGB2GRAY);
  return grey;
}

}  // namespace modex::render
