#include "embree_single_ray.h"

#include <embree3/rtcore.h>
#include <tbb/blocked_range.h>
#include <tbb/parallel_for.h>

#include <limits>
#include <stdexcept>
#include <vector>

#include "multimesh/data/sequence.h"

namespace mm::bench {

struct SingleRayCaster::Scene {
  RTCDevice device = nullptr;
  RTCScene scene = nullptr;
  /// Shared with Embree, which reads up to 16 bytes from a vertex: one float of padding.
  std::vector<float> vertices;
  std::vector<unsigned> indices;

  ~Scene() {
    if (scene != nullptr) rtcReleaseScene(scene);
    if (device != nullptr) rtcReleaseDevice(device);
  }
};

SingleRayCaster::SingleRayCaster(const TriangleMesh& mesh, render::SceneUse use)
    : scene_(std::make_unique<Scene>()) {
  Scene& s = *scene_;
  for (const Eigen::Vector3f& v : mesh.vertices)
    s.vertices.insert(s.vertices.end(), {v.x(), v.y(), v.z()});
  s.vertices.push_back(0.0f);
  for (const Eigen::Vector3i& t : mesh.triangles) {
    s.indices.insert(s.indices.end(), {unsigned(t[0]), unsigned(t[1]), unsigned(t[2])});
  }
  s.device = rtcNewDevice(nullptr);
  if (s.device == nullptr) throw std::runtime_error("Embree: cannot create a device");
  s.scene = rtcNewScene(s.device);
  rtcSetSceneBuildQuality(s.scene, use == render::SceneUse::kManyViews ? RTC_BUILD_QUALITY_HIGH
                                                                       : RTC_BUILD_QUALITY_MEDIUM);
  RTCGeometry geometry = rtcNewGeometry(s.device, RTC_GEOMETRY_TYPE_TRIANGLE);
  rtcSetSharedGeometryBuffer(geometry, RTC_BUFFER_TYPE_VERTEX, 0, RTC_FORMAT_FLOAT3,
                             s.vertices.data(), 0, 3 * sizeof(float), mesh.vertices.size());
  rtcSetSharedGeometryBuffer(geometry, RTC_BUFFER_TYPE_INDEX, 0, RTC_FORMAT_UINT3, s.indices.data(),
                             0, 3 * sizeof(unsigned), mesh.triangles.size());
  rtcCommitGeometry(geometry);
  rtcAttachGeometry(s.scene, geometry);
  rtcReleaseGeometry(geometry);
  rtcCommitScene(s.scene);
  if (rtcGetDeviceError(s.device) != RTC_ERROR_NONE) {
    throw std::runtime_error("Embree: building the single-ray scene failed");
  }
}

SingleRayCaster::~SingleRayCaster() = default;

DepthImage SingleRayCaster::render_depth(const PinholeCamera& camera,
                                         const Pose& T_world_camera) const {
  DepthImage depth(camera.width, camera.height, 0.0f);
  const Eigen::Matrix3d R = T_world_camera.linear();
  const Eigen::Vector3f origin = T_world_camera.translation().cast<float>();
  // Four rows per task, as the ray caster's packets are scheduled.
  tbb::parallel_for(
      tbb::blocked_range<int>(0, camera.height, 4), [&](const tbb::blocked_range<int>& rows) {
        RTCIntersectContext context;
        rtcInitIntersectContext(&context);
        for (int v = rows.begin(); v != rows.end(); ++v) {
          for (int u = 0; u < camera.width; ++u) {
            // Camera-z of the direction is 1, so tfar is the z-depth.
            const Eigen::Vector3f d =
                (R * Eigen::Vector3d((u - camera.cx) / camera.fx, (v - camera.cy) / camera.fy, 1.0))
                    .cast<float>();
            RTCRayHit hit;
            hit.ray.org_x = origin.x();
            hit.ray.org_y = origin.y();
            hit.ray.org_z = origin.z();
            hit.ray.dir_x = d.x();
            hit.ray.dir_y = d.y();
            hit.ray.dir_z = d.z();
            hit.ray.tnear = 0.0f;
            hit.ray.tfar = std::numeric_limits<float>::infinity();
            hit.ray.time = 0.0f;
            hit.ray.mask = 0xFFFFFFFFu;  // Debian's Embree has ray masks: 0 would hit nothing.
            hit.ray.id = 0;
            hit.ray.flags = 0;
            hit.hit.geomID = RTC_INVALID_GEOMETRY_ID;
            hit.hit.instID[0] = RTC_INVALID_GEOMETRY_ID;
            rtcIntersect1(scene_->scene, &context, &hit);
            if (hit.hit.geomID != RTC_INVALID_GEOMETRY_ID) depth.at(u, v) = hit.ray.tfar;
          }
        }
      });
  return depth;
}

SingleRayPassResult single_ray_consistency_pass(const RobotRecording& robot,
                                                const std::vector<SingleRayView>& views,
                                                std::size_t every) {
  SequenceReader::Options options;
  options.every = every;
  SequenceReader reader(robot, *views.front().poses, options);
  SingleRayPassResult result;
  result.residuals.resize(views.size());
  result.frames.resize(views.size());
  for (Frame frame; reader.next(frame);) {
    std::vector<Pose> poses = {frame.T_world_camera};
    for (std::size_t v = 1; v < views.size(); ++v) {
      if (const auto pose = views[v].poses->at(frame.timestamp)) poses.push_back(*pose);
    }
    if (poses.size() < views.size()) continue;
    for (std::size_t v = 0; v < views.size(); ++v) {
      const DepthImage rendered = views[v].map->render_depth(robot.camera, poses[v]);
      std::vector<float> residuals =
          render::abs_residuals(render::depth_residual(frame.depth, rendered));
      for (float r : residuals) result.residuals[v].add(r);
      result.frames[v].push_back(render::residual_stats(std::move(residuals)));
    }
  }
  return result;
}

}  // namespace mm::bench
