// TrackingModelOptions::check (tracking_model.h), alone so that the config's fuzzing harnesses
// can link the options without the TSDF behind them.

#include "multimesh/data/error.h"
#include "multimesh/pipeline/tracking_model.h"

namespace mm::pipeline {

void TrackingModelOptions::check() const {
  if (!(voxel_size > 0)) throw InputError("tracking model: voxel_size must be positive");
  if (!(truncation_voxels >= 1)) {
    throw InputError("tracking model: truncation_voxels must be at least 1");
  }
}

}  // namespace mm::pipeline
