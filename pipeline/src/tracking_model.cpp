// A TSDF of tsdf/ behind odometry's SurfaceModel interface (tracking_model.h).

#include "multimesh/pipeline/tracking_model.h"

#include "multimesh/tsdf/surface_prediction.h"
#include "multimesh/tsdf/tsdf_volume.h"

namespace mm::pipeline {
namespace {

class TsdfTrackingModel : public odometry::SurfaceModel {
 public:
  explicit TsdfTrackingModel(const tsdf::TsdfOptions& options)
      : options_(options), volume_(options) {}

  void clear() override { volume_ = tsdf::TsdfVolume(options_); }

  void integrate(const DepthImage& depth, const PinholeCamera& camera,
                 const Pose& T_world_camera) override {
    volume_.integrate(depth, nullptr, camera, T_world_camera);
  }

  DepthImage predict_depth(const PinholeCamera& camera, const Pose& T_world_camera,
                           const DepthImage& measured, double window) const override {
    return tsdf::predict_depth_near(volume_, camera, T_world_camera, measured, window);
  }

 private:
  tsdf::TsdfOptions options_;
  tsdf::TsdfVolume volume_;
};

}  // namespace

std::shared_ptr<odometry::SurfaceModel> make_tsdf_tracking_model(
    const TrackingModelOptions& options, const odometry::OdometryOptions& tracking) {
  options.check();
  tracking.check();
  tsdf::TsdfOptions t;
  t.voxel_size = options.voxel_size;
  t.truncation = options.truncation_voxels * options.voxel_size;
  t.min_depth = tracking.min_depth;
  t.max_depth = tracking.max_depth;
  t.integrate_color = false;
  return std::make_shared<TsdfTrackingModel>(t);
}

}  // namespace mm::pipeline
