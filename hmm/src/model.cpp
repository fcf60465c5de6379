#include "avmap/hmm/model.hpp"

#include "avmap/kernels/error.hpp"
#include "avmap/kernels/regularize.hpp"
#include "avmap/kernels/linalg.hpp"

#include <Eigen/Cholesky>

#include <cmath>
#include <limits>

namespace avmap::hmm {

std::string_view to_string(CovarianceType type) noexcept { return type == CovarianceType::full ? "full" : "diag"; }

std::string_view to_string(Topology topology) noexcept {
  return topology == Topology::ergodic ? "ergodic" : "left-to-right";
}

CovarianceType parse_covariance_type(std::string_view text, std::string_view who) {
  if (text == "full") return CovarianceType::full;
  if (text == "diag" || text == "diagonal") return CovarianceType::diagonal;
  fail("{}: unknown covariance type '{}' (expected full or diag)", who, text);
}

Topology parse_topology(std::string_view text, std::string_view who) {
  if (text == "ergodic") return Topology::ergodic;
  if (text == "left-to-right" || text == "lr" || text == "left_to_right") return Topology::left_to_right;
  fail("{}: unknown topology '{}' (expected ergodic or left-to-right)", who, text);
}

Eigen::MatrixXd GmmHmm::covariance_of(int k) const {
  if (covariance == CovarianceType::full) return covariances[static_cast<std::size_t>(k)];
  return variances.col(k).asDiagonal();
}

Eigen::MatrixXd GmmHmm::component_variances() const {
  if (covariance == CovarianceType::diagonal) return variances;
  Eigen::MatrixXd v(dim, components());
  for (int k = 0; k < components(); ++k) v.col(k) = covariances[static_cast<std::size_t>(k)].diagonal();
  return v;
}

std::vector<Eigen::MatrixXd> GmmHmm::component_precisions(std::string_view who) const {
  std::vector<Eigen::MatrixXd> p;
  for (int k = 0; k < components(); ++k) {
    if (covariance == CovarianceType::diagonal) {
      p.emplace_back(variances.col(k).cwiseInverse().asDiagonal());
    } else {
      const auto llt = kernels::cholesky(covariances[std::size_t(k)], fmt::format("{}: covariance of component {}", who, k));
      const Eigen::MatrixXd precision = llt.solve(Eigen::MatrixXd::Identity(dim, dim));
      p.push_back(0.5 * (precision + precision.transpose()));
    }
  }
  return p;
}

GmmHmm make_model(int states, int mixtures, int dim, CovarianceType covariance, Topology topology) {
  if (states < 1) fail("make_model: states must be at least 1, got {}", states);
  if (mixtures < 1) fail("make_model: mixtures must be at least 1, got {}", mixtures);
  if (dim < 1) fail("make_model: dimension must be at least 1, got {}", dim);
  constexpr double kNegInf = -std::numeric_limits<double>::infinity();
  GmmHmm m;
  m.states = states;
  m.mixtures = mixtures;
  m.dim = dim;
  m.covariance = covariance;
  m.topology = topology;
  const int k = states * mixtures;
  if (topology == Topology::ergodic) {
    m.log_initial = Eigen::VectorXd::Constant(states, -std::log(double(states)));
    m.log_transition = Eigen::MatrixXd::Constant(states, states, -std::log(double(states)));
  } else {
    m.log_initial = Eigen::VectorXd::Constant(states, kNegInf);
    m.log_initial(0) = 0.0;
    m.log_transition = Eigen::MatrixXd::Constant(states, states, kNegInf);
    for (int j = 0; j < states; ++j) {
      if (j + 1 < states) {
        m.log_transition(j, j) = std::log(0.5);
        m.log_transition(j, j + 1) = std::log(0.5);
      } else {
        m.log_transition(j, j) = 0.0;
      }
    }
  }
  m.log_weights = Eigen::MatrixXd::Constant(states, mixtures, -std::log(double(mixtures)));
  m.means = Eigen::MatrixXd::Zero(dim, k);
  if (covariance == CovarianceType::full)
    m.covariances.assign(static_cast<std::size_t>(k), Eigen::MatrixXd::Identity(dim, dim));
  else
    m.variances = Eigen::MatrixXd::Ones(dim, k);
  return m;
}

namespace {
void check_log_probabilities(const Eigen::Ref<const Eigen::MatrixXd>& log_p, std::string_view who,
                             std::string_view what, bool rows) {
  for (Eigen::Index i = 0; i < log_p.size(); ++i) {
    const double v = log_p.data()[i];
    if (std::isnan(v) || v == std::numeric_limits<double>::infinity() || v > 1e-9)
      fail("{}: {} has an invalid log-probability {}", who, what, v);
  }
  const Eigen::Index n = rows ? log_p.rows() : 1;
  for (Eigen::Index r = 0; r < n; ++r) {
    const double total = rows ? exp_exact(log_p.row(r)).sum() : exp_exact(log_p).sum();
    if (std::abs(total - 1.0) > 1e-6)
      fail("{}: {}{} sums to {} instead of 1", who, what, rows ? fmt::format(" row {}", r) : "", total);
  }
}
}  // namespace

void validate(const GmmHmm& m, std::string_view who) {
  if (m.states < 1 || m.mixtures < 1 || m.dim < 1)
    fail("{}: model has {} states, {} mixtures, dimension {}", who, m.states, m.mixtures, m.dim);
  const int k = m.components();
  if (m.log_initial.size() != m.states) fail("{}: initial probabilities have {} entries, expected {}", who, m.log_initial.size(), m.states);
  if (m.log_transition.rows() != m.states || m.log_transition.cols() != m.states)
    fail("{}: transition matrix is {}×{}, expected {}×{}", who, m.log_transition.rows(), m.log_transition.cols(), m.states, m.states);
  if (m.log_weights.rows() != m.states || m.log_weights.cols() != m.mixtures)
    fail("{}: mixture weights are {}×{}, expected {}×{}", who, m.log_weights.rows(), m.log_weights.cols(), m.states, m.mixtures);
  if (m.means.rows() != m.dim || m.means.cols() != k)
    fail("{}: means are {}×{}, expected {}×{}", who, m.means.rows(), m.means.cols(), m.dim, k);
  check_log_probabilities(m.log_initial, who, "initial distribution", false);
  check_log_probabilities(m.log_transition, who, "transition matrix", true);
  check_log_probabilities(m.log_weights, who, "mixture weights", true);
  if (!m.means.allFinite()) fail("{}: a mean is not finite", who);
  if (m.covariance == CovarianceType::full) {
    if (static_cast<int>(m.covariances.size()) != k) fail("{}: {} covariances, expected {}", who, m.covariances.size(), k);
    for (int c = 0; c < k; ++c) {
      const auto& u = m.covariances[static_cast<std::size_t>(c)];
      if (u.rows() != m.dim || u.cols() != m.dim) fail("{}: covariance {} is {}×{}, expected {}×{}", who, c, u.rows(), u.cols(), m.dim, m.dim);
      if (!u.allFinite()) fail("{}: covariance {} has a non-finite entry", who, c);
      if (!u.isApprox(u.transpose(), 1e-12)) fail("{}: covariance {} is not symmetric", who, c);
      if (!kernels::try_cholesky(u)) fail("{}: covariance {} is not positive definite", who, c);
    }
  } else {
    if (m.variances.rows() != m.dim || m.variances.cols() != k)
      fail("{}: variances are {}×{}, expected {}×{}", who, m.variances.rows(), m.variances.cols(), m.dim, k);
    if (!m.variances.allFinite() || !(m.variances.array() > 0.0).all()) fail("{}: a variance is not finite and positive", who);
  }
}

}  // namespace avmap::hmm
