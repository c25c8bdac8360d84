// Conjugate gradients over ranks (distributed_cg.h).

#include "distributed_cg.h"

#include <spdlog/spdlog.h>

namespace mm::pgo {
namespace {

// solve_iterative_system's tolerance on the relative residual |b - H x| / |b|, and its proximal
// weight (relative to the mean diagonal).
constexpr double kTolerance = 1e-10;
constexpr double kProximal = 1e-10;

using Columns = Eigen::RowVectorXd;  // one number per right-hand side

Columns sum_over_ranks(const Columns& mine, Exchange& exchange) {
  MessageWriter w;
  w.put_array(mine.data(), static_cast<std::size_t>(mine.size()));
  Columns sum = Columns::Zero(mine.size());
  for (const std::string& bytes : exchange.all_gather(w.take())) {
    MessageReader r(bytes);
    Columns theirs(mine.size());
    r.get_array(theirs.data(), static_cast<std::size_t>(theirs.size()));
    sum += theirs;
  }
  return sum;
}

class OverRanks {
 public:
  OverRanks(const Unknowns& u, int block, const GraphIndex& index, const LocalGraph& local,
            Exchange& exchange, int rows)
      : u_(u), block_(block), index_(index), local_(local), exchange_(exchange), own_(rows, 0) {
    for (std::size_t v = 0; v < index.keys.size(); ++v) {
      const int k = u.of_vertex[v];
      if (k < 0 || !local.owns(index.keys[v])) continue;
      for (int i = 0; i < block; ++i) own_[block * k + i] = 1;
    }
  }

  bool own(int row) const { return own_[row] != 0; }

  Eigen::MatrixXd own_only(Eigen::MatrixXd m) const {
    for (int row = 0; row < m.rows(); ++row) {
      if (!own(row)) m.row(row).setZero();
    }
    return m;
  }

  /// Column-wise a . b over the own rows of every rank.
  Columns dot(const Eigen::MatrixXd& a, const Eigen::MatrixXd& b) const {
    Columns mine = Columns::Zero(a.cols());
    for (int row = 0; row < a.rows(); ++row) {
      if (own(row)) mine += a.row(row).cwiseProduct(b.row(row));
    }
    return sum_over_ranks(mine, exchange_);
  }

  /// The boundary rows of `m` take their owners' values.
  void exchange_boundary_rows(Eigen::MatrixXd& m) const {
    if (exchange_.size() == 1) return;
    std::vector<std::string> to_rank(exchange_.size());
    for (int r = 0; r < exchange_.size(); ++r) {
      MessageWriter w;
      for (Key key : local_.send_keys[r]) {
        const int k = u_.of_vertex[index_.index_of.at(key)];
        if (k < 0) continue;  // fixed: every rank holds its value
        for (int i = 0; i < block_; ++i) {
          const Eigen::RowVectorXd row = m.row(block_ * k + i);
          w.put_array(row.data(), static_cast<std::size_t>(row.size()));
        }
      }
      to_rank[r] = w.take();
    }
    const std::vector<std::string> received = exchange_.all_to_all(to_rank);
    for (int r = 0; r < exchange_.size(); ++r) {
      MessageReader reader(received[r]);
      for (Key key : local_.receive_keys[r]) {
        const int k = u_.of_vertex[index_.index_of.at(key)];
        if (k < 0) continue;
        for (int i = 0; i < block_; ++i) {
          Eigen::RowVectorXd row(m.cols());
          reader.get_array(row.data(), static_cast<std::size_t>(row.size()));
          m.row(block_ * k + i) = row;
        }
      }
    }
  }

 private:
  const Unknowns& u_;
  int block_;
  const GraphIndex& index_;
  const LocalGraph& local_;
  Exchange& exchange_;
  std::vector<char> own_;
};

}  // namespace

Eigen::MatrixXd solve_over_ranks(LinearSystem s, const Unknowns& u, int block,
                                 const GraphIndex& index, const LocalGraph& local,
                                 Exchange& exchange, const Eigen::MatrixXd& previous,
                                 int* iterations) {
  const int n = static_cast<int>(s.H.rows());
  const OverRanks ranks(u, block, index, local, exchange, n);
  // The proximal term of solve_iterative_system, from the whole system's mean diagonal.
  Columns diagonal = Columns::Zero(2);  // the own diagonal entries' sum, and their number
  for (int row = 0; row < n; ++row) {
    if (!ranks.own(row)) continue;
    diagonal(0) += s.H.coeff(row, row);
    diagonal(1) += 1;
  }
  diagonal = sum_over_ranks(diagonal, exchange);
  const double eps = diagonal(1) > 0 ? kProximal * diagonal(0) / diagonal(1) : 0;
  for (int k = 0; k < n; ++k) s.H.coeffRef(k, k) += eps;
  s.rhs += eps * previous;
  Eigen::VectorXd inverse_diagonal(n);
  for (int k = 0; k < n; ++k) inverse_diagonal(k) = 1 / s.H.coeff(k, k);

  // Eigen's ConjugateGradient, column by column at once (each column its own step sizes), over
  // the own rows of every rank.
  Eigen::MatrixXd x = previous;
  const int cols = static_cast<int>(s.rhs.cols());
  const Columns rhs_norm2 = ranks.dot(s.rhs, s.rhs);
  Eigen::MatrixXd r = ranks.own_only(s.rhs - s.H * x);
  const Columns threshold = kTolerance * kTolerance * rhs_norm2;
  std::vector<bool> done(cols);
  Columns residual2 = ranks.dot(r, r);
  for (int c = 0; c < cols; ++c) done[c] = rhs_norm2(c) == 0 || residual2(c) <= threshold(c);
  Eigen::MatrixXd p = inverse_diagonal.asDiagonal() * r;
  Columns rz = ranks.dot(r, p);
  const int max_iterations = 2 * static_cast<int>(diagonal(1));  // Eigen's default
  int k = 0;
  for (; k < max_iterations && std::find(done.begin(), done.end(), false) != done.end(); ++k) {
    ranks.exchange_boundary_rows(p);
    const Eigen::MatrixXd q = ranks.own_only(s.H * p);
    const Columns pq = ranks.dot(p, q);
    Columns alpha = Columns::Zero(cols);
    for (int c = 0; c < cols; ++c) alpha(c) = done[c] || pq(c) == 0 ? 0 : rz(c) / pq(c);
    x += ranks.own_only(p) * alpha.asDiagonal();
    r -= q * alpha.asDiagonal();
    residual2 = ranks.dot(r, r);
    for (int c = 0; c < cols; ++c) done[c] = done[c] || residual2(c) < threshold(c);
    const Eigen::MatrixXd z = inverse_diagonal.asDiagonal() * r;
    const Columns rz_next = ranks.dot(r, z);
    Columns beta = Columns::Zero(cols);
    for (int c = 0; c < cols; ++c) beta(c) = done[c] || rz(c) == 0 ? 0 : rz_next(c) / rz(c);
    rz = rz_next;
    p = ranks.own_only(z + p * beta.asDiagonal());
  }
  if (std::find(done.begin(), done.end(), false) != done.end())
    spdlog::debug("chordal relaxation over ranks: CG stopped at {} iterations", k);
  if (iterations != nullptr) *iterations = k;
  ranks.exchange_boundary_rows(x);
  return x;
}

}  // namespace mm::pgo
