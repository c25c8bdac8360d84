#include "multimesh/data/pose.h"

#include <Eigen/SVD>
#include <cmath>

namespace mm {

bool pose_from_tum(double tx, double ty, double tz, double qx, double qy, double qz, double qw,
                   Pose& out) {
  const double values[] = {tx, ty, tz, qx, qy, qz, qw};
  for (double v : values) {
    if (!std::isfinite(v)) return false;
  }
  Eigen::Quaterniond q(qw, qx, qy, qz);
  const double norm = q.norm();
  if (norm < 1e-12) return false;
  q.coeffs() /= norm;
  out = Pose::Identity();
  out.linear() = q.toRotationMatrix();
  out.translation() = Eigen::Vector3d(tx, ty, tz);
  return true;
}

double rotation_angle_between(const Pose& a, const Pose& b) {
  const Eigen::Matrix3d relative = a.linear().transpose() * b.linear();
  return Eigen::AngleAxisd(relative).angle();
}

Eigen::Matrix3d project_to_so3(const Eigen::Matrix3d& m) {
  const Eigen::JacobiSVD<Eigen::Matrix3d> svd(m, Eigen::ComputeFullU | Eigen::ComputeFullV);
  Eigen::Matrix3d d = Eigen::Matrix3d::Identity();
  d(2, 2) = (svd.matrixU() * svd.matrixV().transpose()).determinant() < 0 ? -1 : 1;
  return svd.matrixU() * d * svd.matrixV().transpose();
}

Pose interpolate(const Pose& a, const Pose& b, double alpha) {
  const Eigen::Quaterniond qa(a.linear());
  const Eigen::Quaterniond qb(b.linear());
  Pose out = Pose::Identity();
  out.linear() = qa.slerp(alpha, qb).toRotationMatrix();
  out.translation() = (1.0 - alpha) * a.translation() + alpha * b.translation();
  return out;
}

}  // namespace mm
