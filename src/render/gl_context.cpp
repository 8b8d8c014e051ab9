#include "modex/render/gl_context.h"

#include <EGL/egl.h>
#include <EGL/eglext.h>

#include <cstdio>

#include "modex/core/error.h"

namespace modex::render {
namespace {

[[noreturn]] void fail(const char* call) {
  char code[16];
  std::snprintf(code, sizeof(code), "0x%04X", static_cast<unsigned>(eglGetError()));
  throw Error(std::string("headless OpenGL: ") + call + " failed (EGL error " + code +
              "); rendering needs EGL with Mesa's drivers (Debian: libegl1 libegl-mesa0 libgl1-mesa-dri, "
              "scripts/install_deps.sh installs them)");
}

}  // namespace

GlContext::GlContext() {
  // Mesa's surfaceless platform needs no X server or GPU; without the extension, the default display.
  auto getDisplay = reinterpret_cast<PFNEGLGETPLATFORMDISPLAYEXTPROC>(eglGetProcAddress("eglGetPlatformDisplayEXT"));
  EGLDisplay dpy = getDisplay ? getDisplay(EGL_PLATFORM_SURFACELESS_MESA, EGL_DEFAULT_DISPLAY, nullptr) : EGL_NO_DISPLAY;
  if (dpy == EGL_NO_DISPLAY) dpy = eglGetDisplay(EGL_DEFAULT_DISPLAY);
  if (dpy == EGL_NO_DISPLAY) fail("eglGetDisplay");
  if (!eglInitialize(dpy, nullptr, nullptr)) fail("eglInitialize");
  display_ = dpy;
  const EGLint attrs[] = {EGL_RED_SIZE, 8, EGL_GREEN_SIZE, 8, EGL_BLUE_SIZE, 8, EGL_DEPTH_SIZE, 24,
                          EGL_RENDERABLE_TYPE, EGL_OPENGL_BIT, EGL_NONE};
  EGLConfig cfg = nullptr;
  EGLint n = 0;
  // surfaceless contexts need no config (EGL_KHR_no_config_context); take one when there is one
  if (!eglChooseConfig(dpy, attrs, &cfg, 1, &n)) n = 0;
  if (!eglBindAPI(EGL_OPENGL_API)) fail("eglBindAPI(EGL_OPENGL_API)");
  EGLContext ctx = eglCreateContext(dpy, n ? cfg : EGL_NO_CONFIG_KHR, EGL_NO_CONTEXT, nullptr);
  if (ctx == EGL_NO_CONTEXT) fail("eglCreateContext");
  context_ = ctx;
  makeCurrent();
  // glGetString through EGL: no link to a GL library of our own (MuJoCo loads GL itself)
  using GetString = const unsigned char* (*)(unsigned);
  auto getString = reinterpret_cast<GetString>(eglGetProcAddress("glGetString"));
  const auto text = [&](unsigned e) {
    const unsigned char* s = getString ? getString(e) : nullptr;
    return s ? std::string(reinterpret_cast<const char*>(s)) : std::string("?");
  };
  renderer_ = text(0x1F00) + " " + text(0x1F01) + ", OpenGL " + text(0x1F02);  // GL_VENDOR, GL_RENDERER, GL_VERSION
}

GlContext::~GlContext() {
  if (display_) {
    eglMakeCurrent(display_, EGL_NO_SURFACE, EGL_NO_SURFACE, EGL_NO_CONTEXT);
    if (context_) eglDestroyContext(display_, context_);
    eglTerminate(display_);
  }
}

void GlContext::makeCurrent() {
  if (!eglMakeCurrent(display_, EGL_NO_SURFACE, EGL_NO_SURFACE, context_)) fail("eglMakeCurrent");
}

}  // namespace modex::render
