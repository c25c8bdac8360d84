#include "triangle_bvh.h"

#include <embree3/rtcore.h>

#include <algorithm>
#include <cmath>
#include <stdexcept>
#include <vector>

#include "multimesh/meshing/surface_distance.h"

namespace mm::pipeline {

struct TriangleBvh::Impl {
  const TriangleMesh* mesh = nullptr;
  std::vector<unsigned> faces;  ///< Embree primitive -> index in mesh->triangles
  RTCDevice device = nullptr;
  RTCScene scene = nullptr;
};

namespace {

struct Query {
  const TriangleMesh* mesh;
  const std::vector<unsigned>* faces;
  Eigen::Vector3d p;
  double best;  ///< the query radius until a triangle is found within it
  bool found;
};

/// Embree calls this for every triangle whose bounds meet the query sphere; shrinking the radius
/// prunes the rest of the hierarchy.
bool visit_triangle(RTCPointQueryFunctionArguments* args) {
  auto* q = static_cast<Query*>(args->userPtr);
  const Eigen::Vector3i& f = q->mesh->triangles[(*q->faces)[args->primID]];
  const auto vertex = [&](int i) { return q->mesh->vertices[f[i]].cast<double>().eval(); };
  const double d =
      (meshing::closest_point_on_triangle(q->p, vertex(0), vertex(1), vertex(2)) - q->p).norm();
  if (!(d < q->best)) return false;
  q->best = d;
  q->found = true;
  // Rounded up so that a triangle at exactly this distance in float is not pruned.
  args->query->radius = std::nextafter(float(d), std::numeric_limits<float>::infinity());
  return true;
}

}  // namespace

TriangleBvh::TriangleBvh(const TriangleMesh& mesh) : TriangleBvh(mesh, 0, mesh.triangles.size()) {}

TriangleBvh::TriangleBvh(const TriangleMesh& mesh, std::size_t first_triangle,
                         std::size_t end_triangle)
    : impl_(std::make_unique<Impl>()) {
  impl_->mesh = &mesh;
  const int n = int(mesh.vertices.size());
  // The vertices the faces use, [lowest, highest]: a part of a concatenation holds its own range.
  int lowest = n, highest = -1;
  for (std::size_t t = first_triangle; t < std::min(end_triangle, mesh.triangles.size()); ++t) {
    const Eigen::Vector3i& f = mesh.triangles[t];
    if (f.minCoeff() < 0 || f.maxCoeff() >= n) continue;
    impl_->faces.push_back(unsigned(t));
    lowest = std::min(lowest, f.minCoeff());
    highest = std::max(highest, f.maxCoeff());
  }
  if (impl_->faces.empty()) return;
  impl_->device = rtcNewDevice(nullptr);
  if (!impl_->device) throw std::runtime_error("TriangleBvh: Embree device creation failed");
  impl_->scene = rtcNewScene(impl_->device);
  RTCGeometry geometry = rtcNewGeometry(impl_->device, RTC_GEOMETRY_TYPE_TRIANGLE);
  const int used = highest - lowest + 1;
  auto* vertices = static_cast<float*>(rtcSetNewGeometryBuffer(
      geometry, RTC_BUFFER_TYPE_VERTEX, 0, RTC_FORMAT_FLOAT3, 3 * sizeof(float), used));
  for (int v = 0; v < used; ++v) {
    for (int k = 0; k < 3; ++k) vertices[3 * v + k] = mesh.vertices[lowest + v][k];
  }
  auto* indices = static_cast<unsigned*>(
      rtcSetNewGeometryBuffer(geometry, RTC_BUFFER_TYPE_INDEX, 0, RTC_FORMAT_UINT3,
                              3 * sizeof(unsigned), impl_->faces.size()));
  for (std::size_t i = 0; i < impl_->faces.size(); ++i) {
    for (int k = 0; k < 3; ++k) {
      indices[3 * i + k] = unsigned(mesh.triangles[impl_->faces[i]][k] - lowest);
    }
  }
  rtcCommitGeometry(geometry);
  rtcAttachGeometry(impl_->scene, geometry);
  rtcReleaseGeometry(geometry);
  rtcCommitScene(impl_->scene);
}

TriangleBvh::~TriangleBvh() {
  if (impl_->scene) rtcReleaseScene(impl_->scene);
  if (impl_->device) rtcReleaseDevice(impl_->device);
}

bool TriangleBvh::empty() const { return impl_->faces.empty(); }

double TriangleBvh::distance(const Eigen::Vector3d& p, double radius) const {
  const double inf = std::numeric_limits<double>::infinity();
  if (empty()) return inf;
  Query q{impl_->mesh, &impl_->faces, p, radius, false};
  RTCPointQuery query;
  query.x = float(p.x());
  query.y = float(p.y());
  query.z = float(p.z());
  query.time = 0.0f;
  query.radius = std::isfinite(radius) ? std::nextafter(float(radius), float(inf)) : float(inf);
  RTCPointQueryContext context;
  rtcInitPointQueryContext(&context);
  rtcPointQuery(impl_->scene, &query, &context, visit_triangle, &q);
  return q.found ? q.best : inf;
}

}  // namespace mm::pipeline
