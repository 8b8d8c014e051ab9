// Renders in-hand scene variants offscreen (MuJoCo 2.2, EGL surfaceless with
// Mesa's software renderer) to PPM files, for the pictures in docs/inhand.md.
// Built and run by scripts/render_inhand.sh; not part of the package's targets.
#include <mujoco/mujoco.h>

#include <cstdio>
#include <memory>
#include <string>
#include <vector>

#include "modex/core/error.h"
#include "modex/core/inhand.h"
#include "modex/render/gl_context.h"

int main(int argc, char** argv) {
  if (argc < 4 || (argc - 2) % 2) {
    std::fprintf(stderr, "usage: render_inhand OUT_PREFIX TASK VARIANT [TASK VARIANT ...]\n");
    return 2;
  }
  std::unique_ptr<modex::render::GlContext> gl;
  try {
    gl = std::make_unique<modex::render::GlContext>();
  } catch (const modex::Error& e) {
    std::fprintf(stderr, "%s\n", e.what());
    return 1;
  }
  for (int i = 2; i + 1 < argc; i += 2) {
    modex::InHandEnv env(argv[i], [] { modex::InHandOptions o; o.randomise_object_pose = false; return o; }());
    env.reset(3, argv[i + 1]);
    const mjModel* m = env.model().mj();
    mjvScene scn;
    mjvOption opt;
    mjvCamera cam;
    mjrContext con;
    mjv_defaultScene(&scn);
    mjv_defaultOption(&opt);
    mjv_defaultCamera(&cam);
    mjr_defaultContext(&con);
    mjv_makeScene(m, &scn, 2000);
    mjr_makeContext(m, &con, mjFONTSCALE_100);
    mjr_setBuffer(mjFB_OFFSCREEN, &con);
    opt.sitegroup[0] = 1;
    const Eigen::Vector3d c = env.model().startObjectPosition();
    cam.type = mjCAMERA_FREE;
    cam.lookat[0] = c.x();
    cam.lookat[1] = c.y() - 0.06;
    cam.lookat[2] = c.z() + 0.09;
    cam.distance = 0.5;
    cam.azimuth = 150;
    cam.elevation = -30;
    const int w = 640, h = 480;
    mjrRect vp = {0, 0, w, h};
    mjv_updateScene(m, env.mjdata(), &opt, nullptr, &cam, mjCAT_ALL, &scn);
    mjr_render(vp, &scn, &con);
    std::vector<unsigned char> rgb(3 * w * h);
    mjr_readPixels(rgb.data(), nullptr, vp, &con);
    const std::string out = std::string(argv[1]) + argv[i] + "_" + argv[i + 1] + ".ppm";
    FILE* f = std::fopen(out.c_str(), "wb");
    std::fprintf(f, "P6\n%d %d\n255\n", w, h);
    for (int y = h - 1; y >= 0; --y) std::fwrite(&rgb[3 * w * y], 1, 3 * w, f);  // GL rows are bottom-up
    std::fclose(f);
    std::printf("%s\n", out.c_str());
    mjr_freeContext(&con);
    mjv_freeScene(&scn);
  }
  return 0;
}
