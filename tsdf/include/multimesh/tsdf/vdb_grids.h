#pragma once
// The OpenVDB grids behind TsdfVolume. Internal: included only by .cpp files of tsdf/ and meshing/,
// so that the rest of the program needs no OpenVDB headers.
//
// Three trees with one topology: every allocated 8^3 leaf exists in all three at the same origin,
// and a voxel is active (observed) in all three or in none. Voxel (i, j, k) has its centre at
// (i, j, k) * voxel_size in the world frame.

#include <openvdb/openvdb.h>

#include "multimesh/tsdf/tsdf_volume.h"

namespace mm::tsdf {

struct TsdfVolume::Grids {
  openvdb::FloatGrid::Ptr
      distance;                    ///< metres, in [-truncation, truncation]; background +truncation
  openvdb::FloatGrid::Ptr weight;  ///< accumulated weight; background 0
  openvdb::Vec3fGrid::Ptr color;   ///< running average RGB in [0, 255]; background 0
};

}  // namespace mm::tsdf
