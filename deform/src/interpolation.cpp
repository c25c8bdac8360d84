#include "interpolation.h"

#include <tbb/blocked_range.h>
#include <tbb/parallel_for.h>

#include <cmath>
#include <nanoflann.hpp>

#include "multimesh/deform/deformation_graph.h"

namespace mm::deform {

int interpolation_weights(const double* sorted_distances, int count, int k, double* weights) {
  if (count <= 0 || k <= 0) return 0;
  // Eq. 13 takes dmax from the (k+1)-th nearest node, which therefore gets weight 0 and is not
  // used (Kimera-PGMO sums over k+1 nodes: an off-by-one we do not repeat). With fewer nodes than
  // k+1 in the whole graph there is no (k+1)-th: dmax is then twice the farthest distance.
  const int used = count > k ? k : count;
  const double dmax = count > k ? sorted_distances[k] : 2.0 * sorted_distances[count - 1];
  double sum = 0;
  for (int j = 0; j < used; ++j) {
    const double ratio = dmax > 0 ? sorted_distances[j] / dmax : 1.0;
    const double s = ratio < 1.0 ? (1.0 - ratio) * (1.0 - ratio) : 0.0;
    weights[j] = s;
    sum += s;
  }
  if (sum > 0) {
    for (int j = 0; j < used; ++j) weights[j] /= sum;
  } else {
    // Every used node ties with dmax: the limit of the normalised eq. 13 is equal weights.
    for (int j = 0; j < used; ++j) weights[j] = 1.0 / used;
  }
  return used;
}

namespace {

struct NodeCloud {
  const std::vector<Eigen::Vector3d>* points;
  std::size_t kdtree_get_point_count() const { return points->size(); }
  double kdtree_get_pt(std::uint32_t index, std::size_t dim) const { return (*points)[index][dim]; }
  template <class Box>
  bool kdtree_get_bbox(Box&) const {
    return false;
  }
};

using NodeTree =
    nanoflann::KDTreeSingleIndexAdaptor<nanoflann::L2_Simple_Adaptor<double, NodeCloud>, NodeCloud,
                                        3, std::uint32_t>;

}  // namespace

struct Interpolator::Tree {
  NodeCloud cloud;
  NodeTree index;
  explicit Tree(const std::vector<Eigen::Vector3d>& points)
      : cloud{&points}, index(3, cloud, nanoflann::KDTreeSingleIndexAdaptorParams(10)) {
    index.buildIndex();
  }
};

Interpolator::Interpolator(const std::vector<Eigen::Vector3d>& node_positions,
                           const std::vector<Eigen::Vector3d>& node_translations,
                           const std::vector<Eigen::Quaterniond>& node_rotations, int k)
    : g_(node_positions), t_(node_translations), k_(k) {
  R_.reserve(node_rotations.size());
  for (const Eigen::Quaterniond& q : node_rotations) {
    R_.push_back(q.normalized().toRotationMatrix());
    has_rotations_ =
        has_rotations_ || !q.coeffs().isApprox(Eigen::Quaterniond::Identity().coeffs(), 0);
  }
  tree_ = std::make_unique<Tree>(g_);
}

Interpolator::~Interpolator() = default;

int Interpolator::weights(const Eigen::Vector3d& v, std::uint32_t* nodes, double* weights) const {
  if (g_.empty()) return 0;
  const int wanted = k_ + 1;
  double squared[64];
  const int found = static_cast<int>(tree_->index.knnSearch(v.data(), wanted, nodes, squared));
  double distances[64];
  for (int j = 0; j < found; ++j) distances[j] = std::sqrt(squared[j]);
  return interpolation_weights(distances, found, k_, weights);
}

Eigen::Vector3d Interpolator::deform_point(const Eigen::Vector3d& v,
                                           Eigen::Matrix3d* blended_rotation) const {
  std::uint32_t nodes[64];
  double w[64];
  const int used = weights(v, nodes, w);
  // A vertex keeps its offset from each node, turned by the node's rotation, so local shape
  // survives the correction. Without rotations R_j = I (the seed's Kimera-Multi simplification).
  Eigen::Vector3d moved = Eigen::Vector3d::Zero();
  Eigen::Matrix3d blended = Eigen::Matrix3d::Zero();
  for (int j = 0; j < used; ++j) {
    const std::uint32_t n = nodes[j];
    if (has_rotations_) {
      moved += w[j] * (R_[n] * (v - g_[n]) + t_[n]);
      blended += w[j] * R_[n];
    } else {
      moved += w[j] * (v - g_[n] + t_[n]);
    }
  }
  if (blended_rotation) *blended_rotation = has_rotations_ ? blended : Eigen::Matrix3d::Identity();
  return moved;
}

void Interpolator::deform_in_place(TriangleMesh& mesh, std::size_t begin, std::size_t end) const {
  const bool turn_normals = has_rotations_ && mesh.normals.size() == mesh.vertices.size();
  tbb::parallel_for(tbb::blocked_range<std::size_t>(begin, end, 1024),
                    [&](const tbb::blocked_range<std::size_t>& range) {
                      for (std::size_t i = range.begin(); i < range.end(); ++i) {
                        Eigen::Matrix3d blended;
                        const Eigen::Vector3d v = mesh.vertices[i].cast<double>();
                        mesh.vertices[i] =
                            deform_point(v, turn_normals ? &blended : nullptr).cast<float>();
                        if (!turn_normals) continue;
                        const Eigen::Vector3d n = blended * mesh.normals[i].cast<double>();
                        if (n.norm() > 0) mesh.normals[i] = n.normalized().cast<float>();
                      }
                    });
}

}  // namespace mm::deform
