// The XHAND object scenes (cube, orange, cylinder; issue 15) and the simulated
// camera that renders them: objects rest in the palm, the rendered image has
// the tag where the object is, rendering is deterministic, the tracker's pose
// from a rendered image agrees with the scene's ground truth, and a finger or
// the object itself hides the tag.
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <memory>
#include <random>

#include "modex/core/error.h"
#include "modex/core/inhand_layout.h"
#include "modex/core/object_scene.h"
#include "modex/core/rotation_data.h"
#include "modex/core/rotation_task.h"
#include "modex/render/scene_camera.h"
#include "modex/vision/tracker.h"

using namespace modex;

namespace {

// The scene with the zero action held for `seconds`.
void settle(ObjectScene& s, double seconds) {
  s.stepFrames(static_cast<int>(std::lround(seconds / s.timestep())));
}

double angleBetween(const Eigen::Matrix3d& a, const Eigen::Matrix3d& b) {
  return Eigen::AngleAxisd(a.transpose() * b).angle();
}

const std::string kTags = defaultPackageRoot() + "/config/tags/objects.yaml";

// The tags the tracker's file gives an object: a bundle's (the cube's five), else its one.
size_t tagsOf(const std::string& object) {
  for (const auto& b : vision::loadTrackerConfig(kTags).bundles) {
    if (b.name == object) return b.tags.size();
  }
  return 1;
}

struct Rendering {
  std::unique_ptr<render::GlContext> gl;
  mjModel* model = nullptr;
  mjData* data = nullptr;
  std::unique_ptr<render::SceneCamera> camera;
  Rendering(const ObjectScene& scene, const render::Effects& effects = {},
            const render::Placement& place = render::Placement{}) {
    gl = std::make_unique<render::GlContext>();
    model = mj_copyModel(nullptr, scene.mj());
    // every tag the object carries is drawn (the camera draws its own copy's; counted here)
    EXPECT_EQ(render::drawTagTextures(model), static_cast<int>(tagsOf(scene.object())));
    data = mj_makeData(model);
    camera = std::make_unique<render::SceneCamera>(model, render::Intrinsics{}, effects);
    camera->setPose(place.pose());
  }
  ~Rendering() {
    camera.reset();
    mj_deleteData(data);
    mj_deleteModel(model);
  }
  cv::Mat grey(const ObjectScene& scene) {
    mj_copyData(data, model, scene.mjdata());
    mj_forward(model, data);
    return camera->renderGrey(data);
  }
};

vision::CameraModel cameraModel() {
  const render::Intrinsics k;
  return vision::CameraModel::pinhole(k.width, k.height, k.fx, k.fy, k.cx, k.cy);
}

// The truth the tracker should report for `name`: the object frame (a bundle:
// the object's own; a single tag: the tag's, on the top face) in the camera frame.
Eigen::Isometry3d truthInCamera(const ObjectScene& scene, const vision::TrackerConfig& cfg, const std::string& name,
                                const Eigen::Isometry3d& world_T_camera) {
  Eigen::Isometry3d object_T_tracked = Eigen::Isometry3d::Identity();
  for (const auto& t : cfg.tags) {
    if (t.name == name) {
      const int site = mj_name2id(scene.mj(), mjOBJ_SITE, "object_tag");
      object_T_tracked.translation() = Eigen::Map<const Eigen::Vector3d>(scene.mj()->site_pos + 3 * site);
    }
  }
  return world_T_camera.inverse() * scene.objectPose() * object_T_tracked;
}

}  // namespace

TEST(ObjectScene, KnowsTheThreeObjectsAndRefusesOthers) {
  const auto names = objectSceneNames();
  EXPECT_EQ(names, (std::vector<std::string>{"cube", "cylinder", "orange"}));
  try {
    ObjectScene s("banana");
    FAIL() << "an unknown object was accepted";
  } catch (const Error& e) {
    EXPECT_NE(std::string(e.what()).find("banana"), std::string::npos) << e.what();
    EXPECT_NE(std::string(e.what()).find("cube"), std::string::npos) << e.what();
  }
}

// Every object comes to rest in the palm under the zero action and stays there.
TEST(ObjectScene, EveryObjectComesToRestInThePalmAndStays) {
  for (const auto& name : objectSceneNames()) {
    ObjectScene s(name);
    EXPECT_EQ(s.jointNames().size(), 12u);
    settle(s, 2.0);
    const Eigen::Isometry3d rest = s.objectPose();
    const Eigen::Isometry3d hand = s.handFrame();
    const double speed = s.objectLinearVelocity().norm();
    settle(s, 3.0);
    const Eigen::Isometry3d later = s.objectPose();
    const double moved = (later.translation() - rest.translation()).norm();
    const double turned = angleBetween(rest.linear(), later.linear());
    const Eigen::Vector3d in_hand = hand.inverse() * later.translation();
    std::printf("%s: at rest %.2f mm/s after 2 s; over the next 3 s moved %.3f mm, turned %.3f deg; "
                "in the hand frame (%.1f, %.1f, %.1f) mm\n",
                name.c_str(), 1e3 * speed, 1e3 * moved, turned * 180 / M_PI, 1e3 * in_hand.x(), 1e3 * in_hand.y(),
                1e3 * in_hand.z());
    // measured: at most 0.20 mm/s (the cube, leaning on the fingers), then 0.19 mm and 0.35 deg in 3 s
    EXPECT_LT(speed, 0.001) << name;
    EXPECT_LT(moved, 0.001) << name;
    EXPECT_LT(turned, 1.5 * M_PI / 180) << name;
    // over the palm (hand frame: the palm box spans x -0.05..0.04, z -0.1..0, its face at y 0.01)
    EXPECT_GT(in_hand.y(), 0.01) << name;
    EXPECT_GT(in_hand.x(), -0.06) << name;
    EXPECT_LT(in_hand.x(), 0.05) << name;
    EXPECT_GT(in_hand.z(), -0.14) << name;
    EXPECT_LT(in_hand.z(), 0.0) << name;
  }
}

// The fingers reach the cube's sides: random actions turn it both ways, by more than 15
// deg in some trials. The first scene (the cube on the palm's centre) failed this: its
// fingers did not reach it (4 of 200 trials past 15 deg, the largest turn 16 deg), and
// no planner could turn it (docs/real_inhand.md, "The scenes' reach").
TEST(ObjectScene, RandomActionsTurnTheCubeBothWays) {
  ObjectScene s("cube");
  const RandomActionTurns r = randomActionTurns(s, 200, 2, 1.0);
  const auto& t = r.turns;
  ASSERT_GT(t.size(), 150u) << "the cube kept near and upright";
  const auto over15 = std::count_if(t.begin(), t.end(), [](double y) { return std::abs(y) > 15 * M_PI / 180; });
  std::printf("cube: %zu / 200 kept, turns %.1f .. %.1f deg, %ld past 15 deg\n", t.size(), t.front() * 180 / M_PI,
              t.back() * 180 / M_PI, static_cast<long>(over15));
  // measured here: 177 kept, -34.7 .. +55.1 deg, 25 past 15 deg
  EXPECT_GE(over15, 12);
  EXPECT_GT(t.back(), 30 * M_PI / 180);
  EXPECT_LT(t.front(), -15 * M_PI / 180);
  EXPECT_THROW(randomActionTurns(s, 0, 2, 1.0), Error);
  EXPECT_THROW(randomActionTurns(s, 10, 2, std::nan("")), Error);
}

// tagInSight (geometry: rays from the camera's eye) says what the rendered image and
// the tracker say: seen at rest, hidden under a curled finger, and the
// same verdict as the tracker over states reached by random actions.
TEST(ObjectScene, TagInSightAgreesWithTheTracker) {
  const vision::TrackerConfig cfg = vision::loadTrackerConfig(kTags);
  ObjectScene s("cube");
  settle(s, 1.0);
  Rendering r(s);
  vision::TagTracker tracker(cfg);
  const Eigen::Vector3d eye = render::Placement{}.eye;
  auto tracked = [&](const mjData* d) {
    mj_copyData(r.data, r.model, d);
    mj_forward(r.model, r.data);
    return !tracker.process(r.camera->renderGrey(r.data), cameraModel()).poses.empty();
  };
  ASSERT_TRUE(tracked(s.mjdata()));
  EXPECT_TRUE(s.tagInSight(s.mjdata(), eye));
  // a finger curled over the top, posed in a copy (as FingerOverTheTagHidesIt)
  mjData* curled = mj_makeData(s.mj());
  mj_copyData(curled, s.mj(), s.mjdata());
  for (const char* j : {"mid_1", "mid_2"}) curled->qpos[s.mj()->jnt_qposadr[mj_name2id(s.mj(), mjOBJ_JOINT, j)]] = 1.57;
  mj_forward(s.mj(), curled);
  EXPECT_FALSE(tracked(curled));
  EXPECT_FALSE(s.tagInSight(curled, eye));
  mj_deleteData(curled);
  // random actions, 0.3 s each, from the rest: the two verdicts state by state
  std::mt19937 rng(3);
  std::uniform_real_distribution<double> u(-1, 1);
  int agree = 0, seen = 0, states = 0;
  for (int episode = 0; episode < 6; ++episode) {
    s.reset(episode);
    settle(s, 0.5);
    for (int k = 0; k < 10; ++k, ++states) {
      Eigen::VectorXd a(s.actionDim());
      for (int i = 0; i < a.size(); ++i) a[i] = u(rng);
      ASSERT_TRUE(s.setAction(a));
      settle(s, 0.3);
      const bool by_rays = s.tagInSight(s.mjdata(), eye), by_tracker = tracked(s.mjdata());
      agree += by_rays == by_tracker;
      seen += by_tracker;
    }
  }
  std::printf("tag in sight: rays and tracker agree on %d of %d states (tracker saw it in %d)\n", agree, states, seen);
  // measured 57 of 60 with the top tag alone, 55 with the cube's five (in two the tracker
  // decodes the top tag where a ray is blocked, in three the rays see a tag it does not decode)
  EXPECT_GE(agree, states * 85 / 100);
  EXPECT_GT(seen, 0);
  EXPECT_LT(seen, states);  // random actions hide it sometimes: both verdicts were tested
}

TEST(ObjectScene, RefusesANonFinitePose) {
  ObjectScene s("cube");
  const Eigen::Vector3d before = s.objectPose().translation();
  Eigen::Isometry3d bad = Eigen::Isometry3d::Identity();
  bad.translation().x() = std::nan("");
  std::string why;
  EXPECT_FALSE(s.setObjectPose(bad, &why));
  EXPECT_NE(why.find("finite"), std::string::npos);
  EXPECT_EQ(s.objectPose().translation(), before);
}

TEST(SceneCamera, RefusesBadIntrinsicsAndEffects) {
  render::Intrinsics k;
  k.fy = 600;  // fx 615
  EXPECT_NE(k.problem().find("square pixels"), std::string::npos);
  render::Effects e;
  e.noise_sigma = -1;
  EXPECT_FALSE(e.problem().empty());
  ObjectScene s("cube");
  render::GlContext gl;
  render::Intrinsics big;
  big.width = 1600;  // the scenes' buffer is 1280 x 800
  big.cx = 800;
  try {
    render::SceneCamera cam(s.mj(), big);
    FAIL() << "an image larger than the offscreen buffer was accepted";
  } catch (const Error& err) {
    EXPECT_NE(std::string(err.what()).find("offscreen"), std::string::npos) << err.what();
  }
}

// Size, a tag where the cube is (black and white, not blank), and the same image twice.
TEST(SceneCamera, RendersTheTagDeterministically) {
  ObjectScene s("cube");
  settle(s, 1.0);
  Rendering r(s);
  std::printf("renderer: %s\n", r.gl->renderer().c_str());
  const cv::Mat a = r.grey(s), b = r.grey(s);
  ASSERT_EQ(a.cols, 640);
  ASSERT_EQ(a.rows, 480);
  ASSERT_EQ(a.type(), CV_8UC1);
  EXPECT_EQ(cv::norm(a, b, cv::NORM_INF), 0.0) << "two renders of one state differ";
  // the tag's region: the cube's centre projected, +- 15 px (the tag is ~55 px wide here)
  const Eigen::Vector3d c = render::Placement{}.pose().inverse() * s.objectPose().translation();
  const render::Intrinsics k;
  const int u = static_cast<int>(k.fx * c.x() / c.z() + k.cx), v = static_cast<int>(k.fy * c.y() / c.z() + k.cy);
  cv::Mat roi = a(cv::Rect(u - 15, v - 15, 30, 30));
  double lo = 0, hi = 0;
  cv::minMaxLoc(roi, &lo, &hi);
  std::printf("tag region at (%d, %d): grey %g..%g\n", u, v, lo, hi);
  EXPECT_LT(lo, 70);   // ink
  EXPECT_GT(hi, 170);  // paper
  // noise: the same seed, the same frames; another seed, others
  render::Effects noisy;
  noisy.noise_sigma = 4;
  noisy.blur_sigma = 0.8;
  Rendering n1(s, noisy), n2(s, noisy);
  const cv::Mat x = n1.grey(s), y = n2.grey(s);
  EXPECT_EQ(cv::norm(x, y, cv::NORM_INF), 0.0);
  EXPECT_GT(cv::norm(x, a, cv::NORM_L1) / a.total(), 1.0);
}

// The tracker, given only the rendered image and K, finds each object's tag
// where the scene has it; after the object is moved and turned too.
TEST(SceneCamera, TrackerPoseAgreesWithGroundTruth) {
  const vision::TrackerConfig cfg = vision::loadTrackerConfig(kTags);
  for (int samples : {0, 4})  // not anti-aliased (the default, 3.5x faster) and anti-aliased
  for (const auto& name : objectSceneNames()) {
    ObjectScene s(name);
    settle(s, 1.0);
    render::Effects effects;
    effects.antialias_samples = samples;
    Rendering r(s, effects);
    vision::TagTracker tracker(cfg);
    for (int trial = 0; trial < 3; ++trial) {
      if (trial > 0) {  // moved by hand: 1 cm along x, turned about the vertical
        Eigen::Isometry3d p = s.objectPose();
        p.translation().x() += 0.01 * (trial == 1 ? 1 : -1);
        p.linear() = Eigen::AngleAxisd(trial == 1 ? 0.6 : -1.1, Eigen::Vector3d::UnitZ()).toRotationMatrix() * p.linear();
        ASSERT_TRUE(s.setObjectPose(p));
      }
      const auto result = tracker.process(r.grey(s), cameraModel());
      const vision::TrackedPose* seen = nullptr;
      for (const auto& p : result.poses) if (p.name == name) seen = &p;
      ASSERT_NE(seen, nullptr) << name << " trial " << trial << ": the tag was not found";
      const Eigen::Isometry3d truth = truthInCamera(s, cfg, name, r.camera->pose());
      const double dp = (seen->camera_T_object.translation() - truth.translation()).norm();
      const double da = angleBetween(seen->camera_T_object.linear(), truth.linear());
      const double dyaw = std::remainder(seen->state.yaw - vision::stateYaw(truth.linear()), 2 * M_PI);
      std::printf("samples %d, %s trial %d: position error %.2f mm, rotation error %.2f deg, yaw error %.3f deg\n", samples,
                  name.c_str(), trial, 1e3 * dp, da * 180 / M_PI, dyaw * 180 / M_PI);
      // measured over the 9 views: at most 0.98 mm and 0.11 deg of yaw (the 2 mm / 1 deg)
      EXPECT_LT(dp, 0.002) << name;
      EXPECT_LT(std::abs(dyaw), 1.0 * M_PI / 180) << name;
    }
  }
}

// A camera's noise and a lens's blur: the tag is still found, about as well.
TEST(SceneCamera, TrackerCopesWithNoiseAndBlur) {
  const vision::TrackerConfig cfg = vision::loadTrackerConfig(kTags);
  ObjectScene s("cube");
  settle(s, 1.0);
  render::Effects effects;
  effects.noise_sigma = 4.0;  // grey levels
  effects.blur_sigma = 1.0;   // pixels
  Rendering r(s, effects);
  vision::TagTracker tracker(cfg);
  double worst = 0;
  for (int frame = 0; frame < 5; ++frame) {  // five frames, five noise draws
    const auto result = tracker.process(r.grey(s), cameraModel());
    ASSERT_EQ(result.poses.size(), 1u) << "frame " << frame;
    const Eigen::Isometry3d truth = truthInCamera(s, cfg, "cube", r.camera->pose());
    worst = std::max(worst, (result.poses[0].camera_T_object.translation() - truth.translation()).norm());
  }
  std::printf("noise 4, blur 1 px: worst position error %.2f mm over 5 frames\n", 1e3 * worst);
  EXPECT_LT(worst, 0.002);  // measured 0.60 mm
}

// Hidden tags are not reported: the cube turned tag-down, and a finger between the camera and the tag.
TEST(SceneCamera, HiddenTagIsNotReported) {
  const vision::TrackerConfig cfg = vision::loadTrackerConfig(kTags);
  ObjectScene s("orange");
  settle(s, 1.0);
  Rendering r(s);
  vision::TagTracker tracker(cfg);
  ASSERT_FALSE(tracker.process(r.grey(s), cameraModel()).poses.empty());
  // upside down: the orange itself hides its tag
  Eigen::Isometry3d p = s.objectPose();
  p.linear() = Eigen::AngleAxisd(M_PI, Eigen::Vector3d::UnitX()).toRotationMatrix() * p.linear();
  ASSERT_TRUE(s.setObjectPose(p));
  EXPECT_TRUE(tracker.process(r.grey(s), cameraModel()).poses.empty());
}

TEST(SceneCamera, FingerOverTheTagHidesIt) {
  const vision::TrackerConfig cfg = vision::loadTrackerConfig(kTags);
  ObjectScene s("cube");
  settle(s, 1.0);
  Rendering r(s);
  vision::TagTracker tracker(cfg);
  ASSERT_EQ(tracker.process(r.grey(s), cameraModel()).poses.size(), 1u);
  // the middle finger curled over the cube's top, posed (not simulated): only the renderer is under test
  mj_copyData(r.data, r.model, s.mjdata());
  for (const char* j : {"mid_1", "mid_2"}) r.data->qpos[r.model->jnt_qposadr[mj_name2id(r.model, mjOBJ_JOINT, j)]] = 1.57;
  mj_forward(r.model, r.data);
  const cv::Mat hidden = r.camera->renderGrey(r.data);
  EXPECT_TRUE(tracker.process(hidden, cameraModel()).poses.empty());
}

// The cube carries the tracker's whole bundle: a sticker and a site (the tag's frame) for
// each of its five tags, where config/tags/objects.yaml puts them, z out of the face.
TEST(ObjectScene, TheCubeCarriesEveryTagOfItsBundleWhereTheTrackerExpectsIt) {
  const vision::TrackerConfig cfg = vision::loadTrackerConfig(kTags);
  ObjectScene s("cube");
  const vision::BundleSpec* cube = nullptr;
  for (const auto& b : cfg.bundles) if (b.name == "cube") cube = &b;
  ASSERT_NE(cube, nullptr);
  ASSERT_EQ(cube->tags.size(), 5u);
  const Eigen::Isometry3d world_T_object = s.objectPose();
  for (const auto& t : cube->tags) {
    const std::string name = t.id == cube->tags[0].id ? "object_tag" : "object_tag_" + std::to_string(t.id);
    const int site = mj_name2id(s.mj(), mjOBJ_SITE, name.c_str());
    const int geom = mj_name2id(s.mj(), mjOBJ_GEOM, name.c_str());
    ASSERT_GE(site, 0) << name;
    ASSERT_GE(geom, 0) << name;
    Eigen::Isometry3d world_T_site = Eigen::Isometry3d::Identity();
    world_T_site.translation() = Eigen::Map<const Eigen::Vector3d>(s.mjdata()->site_xpos + 3 * site);
    world_T_site.linear() = Eigen::Map<const Eigen::Matrix<double, 3, 3, Eigen::RowMajor>>(s.mjdata()->site_xmat + 9 * site);
    const Eigen::Isometry3d object_T_site = world_T_object.inverse() * world_T_site;
    EXPECT_LT((object_T_site.translation() - t.object_T_tag.translation()).norm(), 1e-6) << name;
    EXPECT_LT(angleBetween(object_T_site.linear(), t.object_T_tag.linear()), 1e-5) << name;
    // the sticker on the face, 0.2 mm out of it, and its texture the tag's
    const Eigen::Vector3d sticker = world_T_object.inverse() * Eigen::Map<const Eigen::Vector3d>(s.mjdata()->geom_xpos + 3 * geom);
    const Eigen::Vector3d normal = t.object_T_tag.linear().col(2);
    EXPECT_NEAR((sticker - t.object_T_tag.translation()).dot(normal), 0.0002, 1e-6) << name;
    const int mat = s.mj()->geom_matid[geom];
    ASSERT_GE(mat, 0) << name;
    const char* tex = mj_id2name(s.mj(), mjOBJ_TEXTURE, s.mj()->mat_texid[mat]);
    EXPECT_EQ(std::string(tex ? tex : ""), "apriltag_tag36h11_" + std::to_string(t.id)) << name;
  }
}

// A camera tilted towards the wrist (config/cameras/tilted.yaml) keeps the cube: with a
// finger curled over its top the camera above loses it, the tilted one still tracks it
// through a side tag, within the 2 mm / 1 deg, and tagInSight says the same.
TEST(SceneCamera, TheTiltedCameraTracksTheCubeThroughASideTagWhenAFingerCoversTheTop) {
  const vision::TrackerConfig cfg = vision::loadTrackerConfig(kTags);
  const render::Placement tilted = render::loadPlacement("tilted", defaultPackageRoot());
  ObjectScene s("cube");
  settle(s, 1.0);
  Rendering above(s), slanted(s, {}, tilted);
  vision::TagTracker tracker(cfg);
  auto check = [&](const mjData* d, const char* what, bool top_covered) {
    mj_copyData(slanted.data, slanted.model, d);
    mj_forward(slanted.model, slanted.data);
    const auto result = tracker.process(slanted.camera->renderGrey(slanted.data), cameraModel());
    ASSERT_EQ(result.poses.size(), 1u) << what << ": the tilted camera lost the cube";
    const auto& seen = result.poses[0];
    const Eigen::Isometry3d truth = slanted.camera->pose().inverse() * s.objectPoseOf(d);
    const double dp = (seen.camera_T_object.translation() - truth.translation()).norm();
    const double dyaw = std::remainder(seen.state.yaw - vision::stateYaw(truth.linear()), 2 * M_PI);
    std::string ids;
    for (int id : seen.tag_ids) ids += " " + std::to_string(id);
    const Eigen::Vector3d ev = 1e3 * (seen.camera_T_object.translation() - truth.translation());
    std::printf("tilted camera, %s: tags%s, position error %.2f mm (camera x y z %.2f %.2f %.2f), rms %.2f px, "
                "yaw error %.3f deg\n",
                what, ids.c_str(), 1e3 * dp, ev.x(), ev.y(), ev.z(), seen.reprojection_rms_px, dyaw * 180 / M_PI);
    // measured: across the view 0.04 mm at most; in depth 2.43 mm with the top and the -y tag
    // (0.41 px rms: the two faces at 45 deg fit each other less well), 0.29 mm with the side
    // tag alone. The loop's state is u, v and yaw, across the view.
    EXPECT_LT(std::hypot(ev.x(), ev.y()), 1.0) << what;
    EXPECT_LT(dp, 0.004) << what;
    EXPECT_LT(std::abs(dyaw), 1.0 * M_PI / 180) << what;
    const bool side = std::any_of(seen.tag_ids.begin(), seen.tag_ids.end(), [](int id) { return id != 0; });
    EXPECT_TRUE(side) << what << ": a side tag is in view of the tilted camera";
    if (top_covered) {
      EXPECT_EQ(std::count(seen.tag_ids.begin(), seen.tag_ids.end(), 0), 0) << what << ": the top tag is covered";
    }
    EXPECT_TRUE(s.tagInSight(d, tilted.eye)) << what;
  };
  check(s.mjdata(), "at rest", false);
  // the middle finger curled over the top, posed (as FingerOverTheTagHidesIt)
  mjData* curled = mj_makeData(s.mj());
  mj_copyData(curled, s.mj(), s.mjdata());
  for (const char* j : {"mid_1", "mid_2"}) curled->qpos[s.mj()->jnt_qposadr[mj_name2id(s.mj(), mjOBJ_JOINT, j)]] = 1.57;
  mj_forward(s.mj(), curled);
  mj_copyData(above.data, above.model, curled);
  mj_forward(above.model, above.data);
  EXPECT_TRUE(tracker.process(above.camera->renderGrey(above.data), cameraModel()).poses.empty())
      << "the camera above sees the cube under the finger";
  EXPECT_FALSE(s.tagInSight(curled, render::Placement{}.eye));
  check(curled, "a finger over the top", true);
  mj_deleteData(curled);
}

TEST(SceneCamera, APlacementFileThatIsMissingOrBadIsRefusedNamingIt) {
  try {
    render::loadPlacement("no_such_camera", defaultPackageRoot());
    FAIL() << "a missing placement was accepted";
  } catch (const Error& e) {
    EXPECT_NE(std::string(e.what()).find("config/cameras/no_such_camera.yaml"), std::string::npos) << e.what();
  }
  const std::string bad = testing::TempDir() + "/bad_camera.yaml";
  for (const char* text : {"position: [0, 1]\n", "look_at: [0, 0, .nan]\n", "position: [0, 0, 1]\nlook_at: [0, 0, 1]\n"}) {
    FILE* f = std::fopen(bad.c_str(), "w");
    std::fputs(text, f);
    std::fclose(f);
    try {
      render::loadPlacement(bad, defaultPackageRoot());
      FAIL() << "accepted: " << text;
    } catch (const Error& e) {
      EXPECT_NE(std::string(e.what()).find(bad), std::string::npos) << e.what();
    }
  }
  const render::Placement t = render::loadPlacement("tilted", defaultPackageRoot());
  EXPECT_GT((t.eye - render::Placement{}.eye).norm(), 0.1);  // not the default
}

// The yaw from a camera at a slant: relative to the world's axes (the tracker given the
// camera's orientation, as tag_tracker_node's ~yaw_reference_frame does) a turn of the
// cube about its own z reads as the ground truth's turn (rotationAboutOwnZ, the
// rehearsal's truth) also when the cube tilts; relative to the camera-facing
// orientation (the default, right for the camera above) a tilt leaks into the yaw.
TEST(SceneCamera, FromATiltedCameraTheYawAgainstTheWorldsAxesIsTheTurnAboutTheCubesZ) {
  const vision::TrackerConfig cfg = vision::loadTrackerConfig(kTags);
  const render::Placement tilted = render::loadPlacement("tilted", defaultPackageRoot());
  ObjectScene s("cube");
  settle(s, 1.0);
  Rendering r(s, {}, tilted);
  vision::TagTracker facing(cfg), world(cfg);
  world.setYawReference(r.camera->pose().linear().transpose());  // camera_R_world
  auto yaw = [&](vision::TagTracker& t) {
    const auto res = t.process(r.grey(s), cameraModel());
    EXPECT_EQ(res.poses.size(), 1u);
    return res.poses.empty() ? std::nan("") : res.poses[0].state.yaw;
  };
  const Eigen::Isometry3d start = s.objectPose();
  const double facing0 = yaw(facing), world0 = yaw(world);
  double worst_world = 0, worst_facing = 0;
  for (const auto& [turn_deg, tilt_deg, axis] : {std::tuple{30.0, 0.0, 0}, std::tuple{30.0, 10.0, 0},
                                                 std::tuple{-20.0, 10.0, 1}, std::tuple{45.0, -8.0, 1}}) {
    Eigen::Isometry3d p = start;
    p.linear() = Eigen::AngleAxisd(tilt_deg * M_PI / 180, axis == 0 ? Eigen::Vector3d::UnitX() : Eigen::Vector3d::UnitY()) *
                 start.linear() * Eigen::AngleAxisd(turn_deg * M_PI / 180, Eigen::Vector3d::UnitZ());
    ASSERT_TRUE(s.setObjectPose(p));
    const double truth = rotationAboutOwnZ(start, s.objectPose());
    const double by_world = std::remainder(yaw(world) - world0 - truth, 2 * M_PI);
    const double by_facing = std::remainder(yaw(facing) - facing0 - truth, 2 * M_PI);
    std::printf("turn %+.0f deg, tilt %+.0f deg about world %c: truth %+.2f deg; yaw against the world %+.2f deg off, "
                "against the camera-facing orientation %+.2f deg off\n",
                turn_deg, tilt_deg, axis == 0 ? 'x' : 'y', truth * 180 / M_PI, by_world * 180 / M_PI, by_facing * 180 / M_PI);
    worst_world = std::max(worst_world, std::abs(by_world));
    worst_facing = std::max(worst_facing, std::abs(by_facing));
  }
  EXPECT_LT(worst_world, 0.5 * M_PI / 180);
  // the reference matters from a slant: without it a 10-degree tilt shows as several degrees of turn
  EXPECT_GT(worst_facing, 2 * worst_world);
  EXPECT_THROW(world.setYawReference(2 * Eigen::Matrix3d::Identity()), Error);
  EXPECT_THROW(world.setYawReference(Eigen::Vector3d(1, 1, -1).asDiagonal()), Error);  // a reflection
}

// The ground-truth exploration behind `modex eval rotate-predict`: each object state
// records the same episodes (the paper's four values first), consecutive within an
// episode, measured from the episode's start, and an episode ends only at its length
// or when the object left the hand or tipped over.
TEST(RotationData, EveryObjectStateRecordsTheSameExplorationFromTheEpisodesStart) {
  ObjectScene scene("cube");
  RotationExploration e;
  e.episodes = 16;
  e.steps = 50;
  e.seed = 3;
  const TransitionSet paper = exploreObjectScene(scene, RotationObjectState::kPaper, e);
  const TransitionSet tilt = exploreObjectScene(scene, RotationObjectState::kTilt, e);
  const TransitionSet full = exploreObjectScene(scene, RotationObjectState::kFull, e);
  EXPECT_EQ(paper.hand, "xhand");
  EXPECT_EQ(tilt.hand, "xhand_tilt");
  EXPECT_EQ(full.hand, "xhand_full");
  EXPECT_EQ(paper.state_dim, 16);
  EXPECT_EQ(tilt.state_dim, 18);
  EXPECT_EQ(full.state_dim, 37);
  for (const TransitionSet* d : {&paper, &tilt, &full}) {
    EXPECT_EQ(d->state_dim, inhandLayout(d->hand).stateDim());
    EXPECT_EQ(d->action_dim, 12);
    ASSERT_EQ(d->size(), paper.size());
    d->validate(d->hand);
  }
  ASSERT_GT(paper.size(), 100u);
  int short_episodes = 0;
  double largest_turn = 0;
  for (size_t i = 0; i < full.size(); ++i) {
    const int sd = full.state_dim;
    const float* s = &full.states[i * sd];
    const float* next = &full.next_states[i * sd];
    for (int k = 0; k < 16; ++k) {  // the richer states begin with the paper's, same values
      ASSERT_EQ(paper.states[i * 16 + k], s[k]) << "row " << i << " value " << k;
      ASSERT_EQ(tilt.states[i * 18 + k], s[k]) << "row " << i << " value " << k;
    }
    ASSERT_EQ(tilt.states[i * 18 + 16], s[16]);
    ASSERT_EQ(tilt.states[i * 18 + 17], s[17]);
    EXPECT_NEAR(std::hypot(s[14], s[15]), 1.0, 1e-5);          // cos, sin of the yaw
    EXPECT_LE(std::hypot(s[16], s[17]), 1.0 + 1e-5);           // the z axis' world x, y
    for (int k = 0; k < 12; ++k) EXPECT_LE(std::abs(full.actions[i * 12 + k]), 1.0f);
    if (full.steps[i] == 0) {  // measured from the start: in the middle of the image, yaw 0
      EXPECT_FLOAT_EQ(s[12], 0.5f);
      EXPECT_FLOAT_EQ(s[13], 0.5f);
      EXPECT_FLOAT_EQ(s[14], 1.0f);
      EXPECT_NEAR(s[15], 0.0f, 1e-6);
    }
    largest_turn = std::max(largest_turn, std::abs(std::atan2(double{next[15]}, double{next[14]})));
    const bool last = i + 1 == full.size() || full.episodes[i + 1] != full.episodes[i];
    if (!last) {  // consecutive: this step's next state is the next row's state
      ASSERT_EQ(full.episodes[i + 1], full.episodes[i]);
      ASSERT_EQ(full.steps[i + 1], full.steps[i] + 1);
      for (int k = 0; k < sd; ++k) ASSERT_EQ(full.states[(i + 1) * sd + k], next[k]) << "row " << i;
    } else if (full.steps[i] + 1 < e.steps) {  // ended early: out of the hand or tipped over
      ++short_episodes;
      const size_t first = i - static_cast<size_t>(full.steps[i]);
      const float* s0 = &full.states[first * sd];
      const Eigen::Vector3d shift((next[12] - 0.5) / 2.40, (next[13] - 0.5) / 3.20, next[18]);
      auto axis = [](const float* x) {
        return Eigen::Vector3d(x[16], x[17], std::sqrt(std::max(0.0, 1.0 - x[16] * x[16] - x[17] * x[17])));
      };
      const double tip = std::acos(std::clamp(axis(next).dot(axis(s0)), -1.0, 1.0));
      EXPECT_TRUE(shift.norm() > 0.039 || tip > 59 * M_PI / 180 || axis(next).z() < 0.05)
          << "episode " << full.episodes[i] << " ended after " << full.steps[i] + 1 << " steps, shift "
          << shift.norm() << " m, tip " << tip * 180 / M_PI << " deg";
    }
  }
  EXPECT_GT(largest_turn, 2 * M_PI / 180) << "the exploration never turned the cube";
  std::printf("%zu pairs in %d episodes, %d ended early, largest turn %.1f deg\n", full.size(), e.episodes,
              short_episodes, largest_turn * 180 / M_PI);
  // the same seed, the same data
  const TransitionSet again = exploreObjectScene(scene, RotationObjectState::kPaper, e);
  EXPECT_EQ(again.states, paper.states);
  EXPECT_EQ(again.actions, paper.actions);
}

TEST(RotationData, UnknownObjectStatesAndEmptyExplorationsAreRefused) {
  try {
    parseRotationObjectState("pose");
    ADD_FAILURE() << "no error";
  } catch (const Error& e) {
    EXPECT_NE(std::string(e.what()).find("paper, tilt, full"), std::string::npos) << e.what();
  }
  ObjectScene scene("cube");
  RotationExploration e;
  e.episodes = 0;
  EXPECT_THROW(exploreObjectScene(scene, RotationObjectState::kTilt, e), Error);
  e.episodes = 1;
  e.mode = "jitter";
  EXPECT_THROW(exploreObjectScene(scene, RotationObjectState::kTilt, e), Error);
  EXPECT_FALSE(isRotationExploreMode("jitter"));
  EXPECT_TRUE(isRotationExploreMode("hold"));
  EXPECT_EQ(rotationObjectStateLayout(parseRotationObjectState("tilt")), "xhand_tilt");
}
