// OSMesa (llvmpipe) back end of the rasteriser: fixed-function OpenGL with the mesh in vertex
// buffer objects. The projection matrix is built straight from the pinhole intrinsics so that pixel
// (u, v) of the z-buffer is the same pixel centre the ray caster traces.

#include "multimesh/render/rasterizer.h"

#include <algorithm>
#include <cmath>
#include <stdexcept>
#include <string>

#include "osmesa_api.h"

namespace mm::render {
namespace {

/// Column-major 4x4 for glLoadMatrixd.
using Matrix4 = Eigen::Matrix<double, 4, 4, Eigen::ColMajor>;

/// Maps camera-frame points (x right, y down, z forward) to clip space with w = z. The +0.5 terms
/// move GL's pixel centres (at half-integers, rows from the bottom) onto ours (integers, rows from
/// the top); the y row flips the image so that row 0 of glReadPixels' output is the bottom row.
Matrix4 projection_from_intrinsics(const PinholeCamera& c, double near_m, double far_m) {
  Matrix4 P = Matrix4::Zero();
  P(0, 0) = 2.0 * c.fx / c.width;
  P(0, 2) = 2.0 * (c.cx + 0.5) / c.width - 1.0;
  P(1, 1) = -2.0 * c.fy / c.height;
  P(1, 2) = 1.0 - 2.0 * (c.cy + 0.5) / c.height;
  // z_ndc = A + B / z: -1 at the near plane, +1 at the far plane.
  P(2, 2) = (far_m + near_m) / (far_m - near_m);
  P(2, 3) = -2.0 * far_m * near_m / (far_m - near_m);
  P(3, 2) = 1.0;
  return P;
}

}  // namespace

struct Rasterizer::Impl {
  const detail::OsMesaApi& gl = detail::osmesa_api();  // throws if OSMesa cannot be loaded
  RasterOptions options;
  OSMesaContext context = nullptr;
  std::vector<std::uint8_t> framebuffer;  // RGBA, what OSMesa draws into
  int fb_width = 0, fb_height = 0;
  GLuint buffers[4] = {0, 0, 0, 0};  // positions, normals, colours, indices
  GLsizei num_indices = 0;
  std::size_t num_vertices = 0;

  void make_current(int width, int height) {
    if (width != fb_width || height != fb_height) {
      framebuffer.assign(std::size_t(width) * height * 4, 0);
      fb_width = width;
      fb_height = height;
    }
    if (!gl.OSMesaMakeCurrent(context, framebuffer.data(), GL_UNSIGNED_BYTE, width, height)) {
      throw std::runtime_error("OSMesa: cannot make the context current at " +
                               std::to_string(width) + "x" + std::to_string(height));
    }
    gl.OSMesaPixelStore(OSMESA_Y_UP, 1);
  }

  void upload(const TriangleMesh& mesh);
  /// Into the colour buffer: `colors` if there is one per vertex, else a uniform grey.
  void upload_colors(const std::vector<Rgb8>& colors);
};

Rasterizer::Rasterizer(const TriangleMesh& mesh, RasterOptions options)
    : impl_(std::make_unique<Impl>()) {
  const detail::OsMesaApi& gl = impl_->gl;
  impl_->options = options;
  // 24-bit depth, no stencil or accumulation buffers (reference-notes.md: works with llvmpipe).
  impl_->context = gl.OSMesaCreateContextExt(OSMESA_RGBA, 24, 0, 0, nullptr);
  if (impl_->context == nullptr) throw std::runtime_error("OSMesa: cannot create a context");
  impl_->make_current(16, 16);
  impl_->upload(mesh);
}

Rasterizer::~Rasterizer() {
  const detail::OsMesaApi& gl = impl_->gl;
  if (impl_->context != nullptr) {
    if (impl_->buffers[0] != 0) {
      impl_->make_current(impl_->fb_width, impl_->fb_height);
      gl.glDeleteBuffers(4, impl_->buffers);
    }
    gl.OSMesaDestroyContext(impl_->context);
  }
}

void Rasterizer::Impl::upload(const TriangleMesh& mesh) {
  const std::size_t n = mesh.vertices.size();
  for (const Eigen::Vector3i& t : mesh.triangles) {
    for (int k = 0; k < 3; ++k) {
      if (t[k] < 0 || std::size_t(t[k]) >= n) {
        throw std::invalid_argument("Rasterizer: triangle index out of range");
      }
    }
  }
  TriangleMesh shaded;
  const TriangleMesh* source = &mesh;
  if (!mesh.has_normals() || mesh.normals.size() != n) {
    // Lighting needs normals; compute them on a copy rather than touching the caller's mesh.
    shaded.vertices = mesh.vertices;
    shaded.triangles = mesh.triangles;
    compute_vertex_normals(shaded);
    source = &shaded;
  }
  num_vertices = n;
  gl.glGenBuffers(4, buffers);
  gl.glBindBuffer(GL_ARRAY_BUFFER, buffers[0]);
  gl.glBufferData(GL_ARRAY_BUFFER, GLsizeiptr(n * sizeof(Eigen::Vector3f)), mesh.vertices.data(),
                  GL_STATIC_DRAW);
  gl.glBindBuffer(GL_ARRAY_BUFFER, buffers[1]);
  gl.glBufferData(GL_ARRAY_BUFFER, GLsizeiptr(n * sizeof(Eigen::Vector3f)), source->normals.data(),
                  GL_STATIC_DRAW);
  upload_colors(mesh.colors);
  gl.glBindBuffer(GL_ELEMENT_ARRAY_BUFFER, buffers[3]);
  gl.glBufferData(GL_ELEMENT_ARRAY_BUFFER,
                  GLsizeiptr(mesh.triangles.size() * sizeof(Eigen::Vector3i)),
                  mesh.triangles.data(), GL_STATIC_DRAW);
  num_indices = GLsizei(mesh.triangles.size() * 3);
  static_assert(sizeof(Eigen::Vector3f) == 3 * sizeof(float), "packed positions");
  static_assert(sizeof(Eigen::Vector3i) == 3 * sizeof(GLuint), "packed indices");
  if (gl.glGetError() != GL_NO_ERROR) throw std::runtime_error("OpenGL: cannot upload the mesh");
}

void Rasterizer::Impl::upload_colors(const std::vector<Rgb8>& mesh_colors) {
  std::vector<std::uint8_t> colors(num_vertices * 3, 160);
  if (mesh_colors.size() == num_vertices) {
    for (std::size_t i = 0; i < num_vertices; ++i) {
      for (int c = 0; c < 3; ++c) colors[3 * i + c] = mesh_colors[i][c];
    }
  }
  gl.glBindBuffer(GL_ARRAY_BUFFER, buffers[2]);
  gl.glBufferData(GL_ARRAY_BUFFER, GLsizeiptr(colors.size()), colors.data(), GL_STATIC_DRAW);
}

void Rasterizer::set_colors(const std::vector<Rgb8>& colors) {
  if (!colors.empty() && colors.size() != impl_->num_vertices) {
    throw std::invalid_argument("Rasterizer: " + std::to_string(colors.size()) + " colours for " +
                                std::to_string(impl_->num_vertices) + " vertices");
  }
  impl_->make_current(impl_->fb_width, impl_->fb_height);
  impl_->upload_colors(colors);
  if (impl_->gl.glGetError() != GL_NO_ERROR) {
    throw std::runtime_error("OpenGL: cannot upload the colours");
  }
}

RasterView Rasterizer::render(const PinholeCamera& camera, const Pose& T_world_camera) {
  if (!camera.valid()) throw std::invalid_argument("Rasterizer: invalid camera");
  const int width = camera.width;
  const int height = camera.height;
  impl_->make_current(width, height);
  const RasterOptions& o = impl_->options;
  const detail::OsMesaApi& gl = impl_->gl;

  gl.glViewport(0, 0, width, height);
  gl.glClearColor(0.f, 0.f, 0.f, 1.f);
  gl.glClearDepth(1.0);
  gl.glClear(GL_COLOR_BUFFER_BIT | GL_DEPTH_BUFFER_BIT);
  gl.glEnable(GL_DEPTH_TEST);
  gl.glDepthFunc(GL_LESS);
  if (o.cull_back_faces) {
    gl.glEnable(GL_CULL_FACE);
    gl.glCullFace(GL_BACK);
    // The optical frame (x right, y down, z forward) is GL's eye frame turned 180 degrees about x,
    // a rotation, not a mirror: counter-clockwise stays the front.
    gl.glFrontFace(GL_CCW);
  } else {
    gl.glDisable(GL_CULL_FACE);
  }

  gl.glMatrixMode(GL_PROJECTION);
  const Matrix4 P = projection_from_intrinsics(camera, o.near_m, o.far_m);
  gl.glLoadMatrixd(P.data());
  gl.glMatrixMode(GL_MODELVIEW);
  const Matrix4 V = T_world_camera.inverse().matrix();
  gl.glLoadMatrixd(V.data());

  // A head-light: a point light at the eye (the origin of eye space), lighting both sides alike so
  // the result does not depend on which way the mesh's triangles wind.
  gl.glEnable(GL_LIGHTING);
  gl.glEnable(GL_LIGHT0);
  gl.glEnable(GL_NORMALIZE);
  const GLfloat eye[4] = {0.f, 0.f, 0.f, 1.f};
  const GLfloat diffuse[4] = {float(1.0 - o.ambient), float(1.0 - o.ambient),
                              float(1.0 - o.ambient), 1.f};
  const GLfloat ambient[4] = {float(o.ambient), float(o.ambient), float(o.ambient), 1.f};
  const GLfloat none[4] = {0.f, 0.f, 0.f, 1.f};
  gl.glLightfv(GL_LIGHT0, GL_POSITION, eye);
  gl.glLightfv(GL_LIGHT0, GL_DIFFUSE, diffuse);
  gl.glLightfv(GL_LIGHT0, GL_AMBIENT, none);
  gl.glLightfv(GL_LIGHT0, GL_SPECULAR, none);
  gl.glLightModelfv(GL_LIGHT_MODEL_AMBIENT, ambient);
  gl.glLightModeli(GL_LIGHT_MODEL_TWO_SIDE, GL_TRUE);
  gl.glEnable(GL_COLOR_MATERIAL);
  gl.glColorMaterial(GL_FRONT_AND_BACK, GL_AMBIENT_AND_DIFFUSE);
  gl.glShadeModel(GL_SMOOTH);

  gl.glEnableClientState(GL_VERTEX_ARRAY);
  gl.glEnableClientState(GL_NORMAL_ARRAY);
  gl.glEnableClientState(GL_COLOR_ARRAY);
  gl.glBindBuffer(GL_ARRAY_BUFFER, impl_->buffers[0]);
  gl.glVertexPointer(3, GL_FLOAT, 0, nullptr);
  gl.glBindBuffer(GL_ARRAY_BUFFER, impl_->buffers[1]);
  gl.glNormalPointer(GL_FLOAT, 0, nullptr);
  gl.glBindBuffer(GL_ARRAY_BUFFER, impl_->buffers[2]);
  gl.glColorPointer(3, GL_UNSIGNED_BYTE, 0, nullptr);
  gl.glBindBuffer(GL_ELEMENT_ARRAY_BUFFER, impl_->buffers[3]);
  if (impl_->num_indices > 0)
    gl.glDrawElements(GL_TRIANGLES, impl_->num_indices, GL_UNSIGNED_INT, nullptr);
  gl.glFinish();

  RasterView view;
  view.color = ColorImage(width, height);
  view.depth = DepthImage(width, height, 0.0f);
  std::vector<GLfloat> zbuffer(std::size_t(width) * height);
  gl.glPixelStorei(GL_PACK_ALIGNMENT, 1);
  gl.glReadPixels(0, 0, width, height, GL_DEPTH_COMPONENT, GL_FLOAT, zbuffer.data());
  if (gl.glGetError() != GL_NO_ERROR) throw std::runtime_error("OpenGL: rendering failed");
  const double A = P(2, 2), B = P(2, 3);
  for (int v = 0; v < height; ++v) {
    const int gl_row = height - 1 - v;  // GL rows count from the bottom
    for (int u = 0; u < width; ++u) {
      const std::size_t i = std::size_t(gl_row) * width + u;
      const std::uint8_t* rgba = &impl_->framebuffer[4 * i];
      for (int c = 0; c < 3; ++c) view.color.at(u, v, c) = rgba[c];
      const double d = zbuffer[i];
      if (d < 1.0) view.depth.at(u, v) = float(B / ((2.0 * d - 1.0) - A));
    }
  }
  return view;
}

Pose look_at(const Eigen::Vector3d& eye, const Eigen::Vector3d& target, const Eigen::Vector3d& up) {
  const Eigen::Vector3d z = (target - eye).normalized();
  Eigen::Vector3d x = z.cross(up);  // image right
  if (x.norm() < 1e-9) x = z.unitOrthogonal();
  x.normalize();
  const Eigen::Vector3d y = z.cross(x);  // image down
  Pose T = Pose::Identity();
  T.linear().col(0) = x;
  T.linear().col(1) = y;
  T.linear().col(2) = z;
  T.translation() = eye;
  return T;
}

namespace {

void bounding_box(const TriangleMesh& mesh, Eigen::Vector3d& lo, Eigen::Vector3d& hi) {
  lo = Eigen::Vector3d::Constant(std::numeric_limits<double>::infinity());
  hi = -lo;
  for (const Eigen::Vector3f& p : mesh.vertices) {
    lo = lo.cwiseMin(p.cast<double>());
    hi = hi.cwiseMax(p.cast<double>());
  }
  if (mesh.vertices.empty()) lo = hi = Eigen::Vector3d::Zero();
}

PinholeCamera overview_camera(int width, int height) {
  PinholeCamera c;
  c.width = width;
  c.height = height;
  // A 50 degree horizontal field of view.
  c.fx = c.fy = 0.5 * width / std::tan(25.0 * M_PI / 180.0);
  c.cx = 0.5 * (width - 1);
  c.cy = 0.5 * (height - 1);
  return c;
}

}  // namespace

std::vector<OverviewView> orbit_views(const TriangleMesh& mesh, int width, int height, int count,
                                      double elevation_deg, const Eigen::Vector3d& up_in) {
  Eigen::Vector3d lo, hi;
  bounding_box(mesh, lo, hi);
  const Eigen::Vector3d up = up_in.normalized();
  const Eigen::Vector3d centre = 0.5 * (lo + hi);
  const double radius = std::max(0.5 * (hi - lo).norm(), 1e-3);
  const PinholeCamera camera = overview_camera(width, height);
  const double half_fov = std::atan(0.5 * std::min(width, height) / camera.fx);
  const double distance = radius / std::sin(half_fov);
  const Eigen::Vector3d a = up.unitOrthogonal();
  const Eigen::Vector3d b = up.cross(a);
  const double elevation = elevation_deg * M_PI / 180.0;
  std::vector<OverviewView> views;
  for (int i = 0; i < count; ++i) {
    const double azimuth = 2.0 * M_PI * i / std::max(count, 1) + M_PI / 4;
    const Eigen::Vector3d dir =
        std::cos(elevation) * (std::cos(azimuth) * a + std::sin(azimuth) * b) +
        std::sin(elevation) * up;
    views.push_back({camera, look_at(centre + distance * dir, centre, up)});
  }
  return views;
}

OverviewView top_down_view(const TriangleMesh& mesh, int width, int height,
                           const Eigen::Vector3d& up_in) {
  Eigen::Vector3d lo, hi;
  bounding_box(mesh, lo, hi);
  const Eigen::Vector3d up = up_in.normalized();
  const Eigen::Vector3d centre = 0.5 * (lo + hi);
  const PinholeCamera camera = overview_camera(width, height);
  const double radius = std::max(0.5 * (hi - lo).norm(), 1e-3);
  const double half_fov = std::atan(0.5 * std::min(width, height) / camera.fx);
  const double distance = radius / std::tan(half_fov);
  // Image "up" along the world's first horizontal axis so the picture is not arbitrarily rotated.
  const Eigen::Vector3d forward = up.unitOrthogonal();
  return {camera, look_at(centre + distance * up, centre, forward)};
}

}  // namespace mm::render
