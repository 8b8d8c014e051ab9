// A headless OpenGL context for MuJoCo 2.2's offscreen renderer: EGL on Mesa's
// surfaceless platform (no display, no window; llvmpipe, Mesa's software
// rasteriser, where there is no GPU). Shared by the simulated camera and
// scripts/render_inhand.cpp. One context per thread; make it current before
// any mjr_* call.
#pragma once
#include <string>

namespace modex::render {

class GlContext {
 public:
  // Creates the context and makes it current on this thread. No EGL display,
  // no OpenGL-capable config or no context: modex::Error naming the EGL call
  // that failed, its error code and the packages that provide it.
  GlContext();
  ~GlContext();
  GlContext(const GlContext&) = delete;
  GlContext& operator=(const GlContext&) = delete;

  void makeCurrent();
  // GL_VENDOR / GL_RENDERER / GL_VERSION as the driver reports them (e.g. "Mesa llvmpipe ...").
  const std::string& renderer() const { return renderer_; }

 private:
  void* display_ = nullptr;
  void* context_ = nullptr;
  std::string renderer_;
};

}  // namespace modex::render
