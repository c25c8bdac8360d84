#pragma once
// OSMesa and the OpenGL functions the rasteriser calls, loaded with dlopen the first time a
// Rasterizer is made. Linking libOSMesa would load it, and LLVM below it (llvmpipe), into every
// process at start-up: 0.05 s of the 0.14 s a command took to start, paid by `map` and `synth` too,
// which never rasterise.

#define GL_GLEXT_PROTOTYPES
#include <GL/gl.h>
#include <GL/glext.h>
#include <GL/osmesa.h>

namespace mm::render::detail {

// X(name) for each function used; decltype(&::name) gives its type from the headers alone.
// clang-format off
#define MM_OSMESA_FUNCTIONS(X)                                                                    \
  X(OSMesaCreateContextExt) X(OSMesaDestroyContext) X(OSMesaMakeCurrent) X(OSMesaPixelStore)     \
  X(glBindBuffer) X(glBufferData) X(glClear) X(glClearColor) X(glClearDepth)                     \
  X(glColorMaterial) X(glColorPointer) X(glCullFace) X(glDeleteBuffers) X(glDepthFunc)           \
  X(glDisable) X(glDrawElements) X(glEnable) X(glEnableClientState) X(glFinish)                  \
  X(glFrontFace) X(glGenBuffers) X(glGetError) X(glLightModelfv) X(glLightModeli)                \
  X(glLightfv) X(glLoadMatrixd) X(glMatrixMode) X(glNormalPointer) X(glPixelStorei)              \
  X(glReadPixels) X(glShadeModel) X(glVertexPointer) X(glViewport)
// clang-format on

/// Pointers to the functions of MM_OSMESA_FUNCTIONS, under their own names.
struct OsMesaApi {
#define MM_OSMESA_MEMBER(name) decltype(&::name) name = nullptr;
  MM_OSMESA_FUNCTIONS(MM_OSMESA_MEMBER)
#undef MM_OSMESA_MEMBER
};

/// The functions, loaded on the first call (thread-safe). Throws std::runtime_error naming the
/// library or the function if OSMesa cannot be loaded (libosmesa6 not installed); a later call
/// tries again.
const OsMesaApi& osmesa_api();

}  // namespace mm::render::detail
