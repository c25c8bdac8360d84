// Embree 3 back end of the ray caster. The scene is built and committed once in the constructor;
// render() traces 8-ray packets (8 consecutive pixels of a row) over row blocks on the TBB pool.
// Every pixel's result depends only on its own ray, so the output is the same for any thread count.

#include "multimesh/render/ray_caster.h"

#include <embree3/rtcore.h>
#include <tbb/blocked_range.h>
#include <tbb/parallel_for.h>

#include <algorithm>
#include <cmath>
#include <limits>
#include <stdexcept>
#include <string>

namespace mm::render {
namespace {

// Rows per parallel task: big enough to amortise scheduling, small enough to balance 2-64 cores.
constexpr int kRowsPerTask = 4;
constexpr int kPacket = 8;

void throw_on_device_error(RTCDevice device, const char* what) {
  const RTCError error = rtcGetDeviceError(device);
  if (error != RTC_ERROR_NONE) {
    throw std::runtime_error(std::string("Embree: ") + what + " failed with error " +
                             std::to_string(static_cast<int>(error)));
  }
}

}  // namespace

struct RayCaster::Impl {
  RTCDevice device = nullptr;
  RTCScene scene = nullptr;
  std::vector<Rgb8> colors;
  std::vector<Eigen::Vector3i> triangles;  ///< kept for colour interpolation
  std::size_t num_triangles = 0;

  ~Impl() {
    if (scene != nullptr) rtcReleaseScene(scene);
    if (device != nullptr) rtcReleaseDevice(device);
  }

  /// What render() needs per pixel; `want_all` false skips normals, colours and ids.
  void trace(const PinholeCamera& camera, const Pose& T_world_camera, bool want_all,
             RenderedView& out) const;
};

RayCaster::RayCaster(const TriangleMesh& mesh, SceneUse use) : impl_(std::make_unique<Impl>()) {
  const std::size_t num_vertices = mesh.vertices.size();
  for (const Eigen::Vector3i& t : mesh.triangles) {
    for (int k = 0; k < 3; ++k) {
      if (t[k] < 0 || std::size_t(t[k]) >= num_vertices) {
        throw std::invalid_argument("RayCaster: triangle index " + std::to_string(t[k]) +
                                    " outside the mesh's " + std::to_string(num_vertices) +
                                    " vertices");
      }
    }
  }
  if (mesh.has_colors() && mesh.colors.size() != num_vertices) {
    throw std::invalid_argument("RayCaster: " + std::to_string(mesh.colors.size()) +
                                " colours for " + std::to_string(num_vertices) + " vertices");
  }
  impl_->device = rtcNewDevice(nullptr);
  if (impl_->device == nullptr) throw std::runtime_error("Embree: cannot create a device");
  impl_->scene = rtcNewScene(impl_->device);
  rtcSetSceneBuildQuality(impl_->scene, use == SceneUse::kManyViews ? RTC_BUILD_QUALITY_HIGH
                                                                    : RTC_BUILD_QUALITY_MEDIUM);
  if (!mesh.triangles.empty()) {
    RTCGeometry geometry = rtcNewGeometry(impl_->device, RTC_GEOMETRY_TYPE_TRIANGLE);
    // Embree allocates these buffers with the padding its SIMD loads need past the last element.
    auto* vertices = static_cast<float*>(rtcSetNewGeometryBuffer(
        geometry, RTC_BUFFER_TYPE_VERTEX, 0, RTC_FORMAT_FLOAT3, 3 * sizeof(float), num_vertices));
    auto* indices = static_cast<unsigned*>(
        rtcSetNewGeometryBuffer(geometry, RTC_BUFFER_TYPE_INDEX, 0, RTC_FORMAT_UINT3,
                                3 * sizeof(unsigned), mesh.triangles.size()));
    throw_on_device_error(impl_->device, "allocating the mesh buffers");
    for (std::size_t i = 0; i < num_vertices; ++i) {
      for (int k = 0; k < 3; ++k) vertices[3 * i + k] = mesh.vertices[i][k];
    }
    for (std::size_t i = 0; i < mesh.triangles.size(); ++i) {
      for (int k = 0; k < 3; ++k) indices[3 * i + k] = unsigned(mesh.triangles[i][k]);
    }
    rtcCommitGeometry(geometry);
    rtcAttachGeometry(impl_->scene, geometry);
    rtcReleaseGeometry(geometry);
  }
  rtcCommitScene(impl_->scene);
  throw_on_device_error(impl_->device, "building the scene");
  impl_->num_triangles = mesh.triangles.size();
  if (mesh.has_colors()) {
    impl_->colors = mesh.colors;
    impl_->triangles = mesh.triangles;
  }
}

RayCaster::~RayCaster() = default;

std::size_t RayCaster::num_triangles() const { return impl_->num_triangles; }

void RayCaster::Impl::trace(const PinholeCamera& camera, const Pose& T_world_camera, bool want_all,
                            RenderedView& out) const {
  if (!camera.valid()) throw std::invalid_argument("RayCaster: invalid camera");
  const int width = camera.width;
  const int height = camera.height;
  out.depth = DepthImage(width, height, 0.0f);
  if (want_all) {
    out.normal = Image<float, 3>(width, height, 0.0f);
    out.color = ColorImage(width, height, 0);
    out.triangle_id = Image<std::int32_t>(width, height, -1);
  }
  const Eigen::Matrix3d R = T_world_camera.linear();
  const Eigen::Vector3d origin = T_world_camera.translation();
  const Eigen::Matrix3d R_camera_world = R.transpose();
  const bool have_colors = !colors.empty();

  tbb::parallel_for(
      tbb::blocked_range<int>(0, height, kRowsPerTask), [&](const tbb::blocked_range<int>& rows) {
        RTCIntersectContext context;
        rtcInitIntersectContext(&context);
        context.flags = RTC_INTERSECT_CONTEXT_FLAG_COHERENT;
        alignas(32) RTCRayHit8 packet;
        alignas(32) int valid[kPacket];
        for (int v = rows.begin(); v != rows.end(); ++v) {
          for (int u0 = 0; u0 < width; u0 += kPacket) {
            for (int k = 0; k < kPacket; ++k) {
              const int u = u0 + k;
              valid[k] = u < width ? -1 : 0;
              // A direction whose camera-z is 1 makes tfar the z-depth (reference-notes.md).
              const Eigen::Vector3d d = R * Eigen::Vector3d((u - camera.cx) / camera.fx,
                                                            (v - camera.cy) / camera.fy, 1.0);
              packet.ray.org_x[k] = float(origin.x());
              packet.ray.org_y[k] = float(origin.y());
              packet.ray.org_z[k] = float(origin.z());
              packet.ray.dir_x[k] = float(d.x());
              packet.ray.dir_y[k] = float(d.y());
              packet.ray.dir_z[k] = float(d.z());
              packet.ray.tnear[k] = 0.0f;
              packet.ray.tfar[k] = std::numeric_limits<float>::infinity();
              packet.ray.time[k] = 0.0f;
              // Debian's Embree is built with ray masks: a zero mask hits nothing.
              packet.ray.mask[k] = 0xFFFFFFFFu;
              packet.ray.id[k] = unsigned(k);
              packet.ray.flags[k] = 0;
              packet.hit.geomID[k] = RTC_INVALID_GEOMETRY_ID;
              packet.hit.instID[0][k] = RTC_INVALID_GEOMETRY_ID;
            }
            rtcIntersect8(valid, scene, &context, &packet);
            for (int k = 0; k < kPacket && u0 + k < width; ++k) {
              if (packet.hit.geomID[k] == RTC_INVALID_GEOMETRY_ID) continue;
              const int u = u0 + k;
              out.depth.at(u, v) = packet.ray.tfar[k];
              if (!want_all) continue;
              const unsigned prim = packet.hit.primID[k];
              out.triangle_id.at(u, v) = std::int32_t(prim);
              Eigen::Vector3d n =
                  R_camera_world *
                  Eigen::Vector3d(packet.hit.Ng_x[k], packet.hit.Ng_y[k], packet.hit.Ng_z[k]);
              const double norm = n.norm();
              if (norm > 0) n /= norm;
              const Eigen::Vector3d ray_c((u - camera.cx) / camera.fx, (v - camera.cy) / camera.fy,
                                          1.0);
              if (n.dot(ray_c) > 0) n = -n;
              for (int c = 0; c < 3; ++c) out.normal.at(u, v, c) = float(n[c]);
              Eigen::Vector3d rgb(128, 128, 128);
              if (have_colors) {
                // Embree's barycentrics: p = (1 - u - v) v0 + u v1 + v v2.
                const Eigen::Vector3i& t = triangles[prim];
                const double bu = packet.hit.u[k], bv = packet.hit.v[k];
                rgb = (1 - bu - bv) * colors[t[0]].cast<double>() +
                      bu * colors[t[1]].cast<double>() + bv * colors[t[2]].cast<double>();
              }
              for (int c = 0; c < 3; ++c) {
                out.color.at(u, v, c) = std::uint8_t(std::clamp(std::lround(rgb[c]), 0L, 255L));
              }
            }
          }
        }
      });
}

RenderedView RayCaster::render(const PinholeCamera& camera, const Pose& T_world_camera) const {
  RenderedView view;
  impl_->trace(camera, T_world_camera, true, view);
  return view;
}

DepthImage RayCaster::render_depth(const PinholeCamera& camera, const Pose& T_world_camera) const {
  RenderedView view;
  impl_->trace(camera, T_world_camera, false, view);
  return std::move(view.depth);
}

ColorImage shaded_color(const RenderedView& view, const PinholeCamera& camera, double ambient) {
  ColorImage out(view.color.width, view.color.height, 0);
  for (int v = 0; v < out.height; ++v) {
    for (int u = 0; u < out.width; ++u) {
      const Eigen::Vector3d ray = camera.unproject(u, v, 1.0).normalized();
      const Eigen::Vector3d n(view.normal.at(u, v, 0), view.normal.at(u, v, 1),
                              view.normal.at(u, v, 2));
      const double shade = ambient + (1.0 - ambient) * std::abs(n.dot(ray));
      for (int c = 0; c < 3; ++c) {
        out.at(u, v, c) =
            std::uint8_t(std::clamp(std::lround(view.color.at(u, v, c) * shade), 0L, 255L));
      }
    }
  }
  return out;
}

}  // namespace mm::render
