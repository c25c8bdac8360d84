#pragma once
// Rigid poses. A pose T_a_b maps points from frame b to frame a (dataset-format.md, "Conventions").

#include <Eigen/Geometry>

namespace mm {

using Pose = Eigen::Isometry3d;

/// Builds a pose from a translation and a quaternion given as (qx, qy, qz, qw), the TUM order.
/// The quaternion is normalised; returns false (and leaves `out` alone) if it is zero or not
/// finite.
bool pose_from_tum(double tx, double ty, double tz, double qx, double qy, double qz, double qw,
                   Pose& out);

/// Geodesic rotation angle between two poses' rotations, in radians.
double rotation_angle_between(const Pose& a, const Pose& b);

/// The rotation nearest `m` in the Frobenius norm (the SVD U V^T with the sign of the last singular
/// direction flipped where needed so the determinant is +1): where a sum or a relaxation of
/// rotation matrices is brought back onto SO(3).
Eigen::Matrix3d project_to_so3(const Eigen::Matrix3d& m);

/// Interpolates between two poses: linear in translation, slerp in rotation; alpha in [0, 1].
Pose interpolate(const Pose& a, const Pose& b, double alpha);

}  // namespace mm
