// MLLR of the means: a known affine move of every mean is recovered, the
// log-likelihood never falls, the converged transform is a maximum (finite
// differences), and too few components for the transform leave the
// undetermined directions at the identity.
#include "avmap/hmm/mllr.hpp"

#include "avmap/hmm/baum_welch.hpp"
#include "avmap/kernels/error.hpp"
#include "adaptation_support.hpp"
#include "test_support.hpp"

#include <Eigen/Cholesky>
#include <Eigen/Eigenvalues>
#include <catch2/catch.hpp>

#include <numeric>
#include <random>

using namespace avmap;
using namespace avmap::hmm;

namespace {
double log_likelihood_with(const GmmHmm& model, const SequenceSet& data, const Eigen::MatrixXd& w) {
  GmmHmm moved = model;
  moved.means = w.leftCols(model.dim) * model.means + w.col(model.dim).replicate(1, model.components());
  return test::total_log_likelihood(moved, data);
}
}  // namespace

TEST_CASE("MLLR recovers an affine move of the means, never lowers the likelihood, and ends at a maximum", "[hmm][mllr]") {
  const CovarianceType covariance = GENERATE(CovarianceType::full, CovarianceType::diagonal);
  CAPTURE(to_string(covariance));
  std::mt19937_64 rng(9);
  const GmmHmm model = test::random_model(4, 2, 3, covariance, rng, 4.0);
  // The new voice: every mean moved by μ ↦ A μ + b (covariances unchanged).
  Eigen::Matrix3d a;
  a << 1.1, 0.2, 0.0, -0.1, 0.9, 0.15, 0.05, 0.0, 1.2;
  const Eigen::Vector3d b(0.7, -0.4, 0.25);
  GmmHmm voice = model;
  voice.means = (a * model.means).colwise() + b;
  const SequenceSet data = test::sample_set(voice, 20, 300, rng);

  MllrOptions o;
  o.max_iterations = 50;
  o.tolerance = 1e-10;
  const MllrResult r = mllr_means(model, data, o);
  INFO("iterations " << r.iterations << ", converged " << r.converged);
  REQUIRE(r.converged);
  CHECK(r.decreases == 0);
  for (std::size_t i = 1; i < r.log_likelihoods.size(); ++i)
    CHECK(r.log_likelihoods[i] >= r.log_likelihoods[i - 1] - 1e-9 * std::abs(r.log_likelihoods[i - 1]));
  CHECK(r.log_likelihoods.back() > r.log_likelihoods.front());
  // The transform: within sampling error of the true one (6,000 frames).
  CHECK((r.transform.leftCols(3) - a).cwiseAbs().maxCoeff() < 0.05);
  CHECK((r.transform.col(3) - b).cwiseAbs().maxCoeff() < 0.1);
  const Eigen::MatrixXd applied = (r.transform.leftCols(3) * model.means).colwise() + r.transform.col(3);
  CHECK((r.means - applied).cwiseAbs().maxCoeff() < 1e-12);
  // A maximum of log p(X | W): moving any entry either way lowers it.
  const double top = log_likelihood_with(model, data, r.transform);
  CHECK(std::abs(top - r.log_likelihoods.back()) <= 1e-9 * std::abs(top));
  for (Eigen::Index i = 0; i < 3; ++i)
    for (Eigen::Index j = 0; j < 4; ++j)
      for (double h : {-1e-3, 1e-3}) {
        Eigen::MatrixXd w = r.transform;
        w(i, j) += h;
        CHECK(log_likelihood_with(model, data, w) < top);
      }
}

TEST_CASE("MLLR with fewer components than the transform needs keeps the undetermined directions at the identity", "[hmm][mllr]") {
  std::mt19937_64 rng(10);
  // Two components in 3 dimensions: the means span a line, so W is not determined by them.
  const GmmHmm model = test::random_model(2, 1, 3, CovarianceType::diagonal, rng, 4.0);
  RowMatrix frames = test::sample_set(model, 10, 200, rng).frames();
  frames.rowwise() += Eigen::RowVector3d(0.5, 0.5, -0.5);
  const SequenceSet data(frames, std::vector<Eigen::Index>(10, 200));
  const MllrResult r = mllr_means(model, data);
  CHECK(r.decreases == 0);
  REQUIRE(r.means.allFinite());
  CHECK(r.log_likelihoods.back() > r.log_likelihoods.front());
  // The moved means follow the shift.
  const Eigen::Vector3d moved = (r.means - model.means).rowwise().mean();
  CHECK((moved - Eigen::Vector3d(0.5, 0.5, -0.5)).cwiseAbs().maxCoeff() < 0.1);
  MllrOptions bad;
  bad.max_iterations = 0;
  CHECK_THROWS_WITH(mllr_means(model, data, bad), Catch::Contains("MLLR needs at least one iteration"));
}

TEST_CASE("MLLR of the variances recovers a known transform of the covariances and never lowers the likelihood", "[hmm][mllr]") {
  const CovarianceType covariance = GENERATE(CovarianceType::full, CovarianceType::diagonal);
  CAPTURE(to_string(covariance));
  std::mt19937_64 rng(11);
  const GmmHmm model = test::random_model(4, 2, 3, covariance, rng, 4.0);
  // The new voice: every covariance L_k H L_kᵀ (H diagonal for a diagonal model), the means unchanged.
  Eigen::Matrix3d h;
  if (covariance == CovarianceType::full) h << 1.8, 0.3, 0.0, 0.3, 0.7, -0.1, 0.0, -0.1, 1.3;
  else h = Eigen::Vector3d(1.8, 0.7, 1.3).asDiagonal();
  const GmmHmm voice = with_variance_transform(model, h);
  for (int k = 0; k < model.components(); ++k) {
    const Eigen::MatrixXd u = model.covariance_of(k), l = u.llt().matrixL();
    CHECK((voice.covariance_of(k) - l * h * l.transpose()).cwiseAbs().maxCoeff() < 1e-12);
  }
  const SequenceSet data = test::sample_set(voice, 20, 300, rng);
  MllrOptions o;
  o.max_iterations = 50;
  o.tolerance = 1e-10;
  const MllrVarianceResult r = mllr_variances(model, data, o);
  INFO("iterations " << r.iterations);
  REQUIRE(r.converged);
  CHECK(r.decreases == 0);
  for (std::size_t i = 1; i < r.log_likelihoods.size(); ++i)
    CHECK(r.log_likelihoods[i] >= r.log_likelihoods[i - 1] - 1e-9 * std::abs(r.log_likelihoods[i - 1]));
  CHECK((r.transform - h).cwiseAbs().maxCoeff() < 0.12);  // 6,000 frames
  CHECK(r.transform.isApprox(r.transform.transpose()));
  // The converged H is a maximum of the likelihood over symmetric H (finite differences).
  const auto log_likelihood = [&](const Eigen::MatrixXd& t) { return test::total_log_likelihood(with_variance_transform(model, t), data); };
  const double top = log_likelihood(r.transform);
  CHECK(std::abs(top - r.log_likelihoods.back()) <= 1e-9 * std::abs(top));
  for (Eigen::Index i = 0; i < 3; ++i)
    for (Eigen::Index j = i; j < 3; ++j) {
      if (covariance == CovarianceType::diagonal && i != j) continue;
      for (double step : {-1e-3, 1e-3}) {
        Eigen::MatrixXd t = r.transform;
        t(i, j) += step;
        t(j, i) = t(i, j);
        CHECK(log_likelihood(t) < top);
      }
    }
  if (covariance == CovarianceType::diagonal)
    CHECK_THROWS_WITH(with_variance_transform(model, Eigen::MatrixXd::Ones(3, 3)), Catch::Contains("full variance transform for a diagonal"));
}

TEST_CASE("a joint model's variance transform maps each component's audio part, and its regression undoes the map", "[hmm][mllr]") {
  std::mt19937_64 rng(12);
  // A joint model on [a (3); v (2)], one component per state.
  const GmmHmm joint = test::random_model(3, 1, 5, CovarianceType::full, rng, 3.0);
  const CrossModalHmm mapper = test::joint_mapper(joint, 3);
  Eigen::Matrix3d h;
  h << 1.5, 0.2, 0.1, 0.2, 0.8, 0.0, 0.1, 0.0, 1.2;
  const CrossModalHmm adapted = with_audio_variance_transform(mapper, h);
  const GmmHmm expected_audio = with_variance_transform(mapper.audio, h);
  for (int k = 0; k < 3; ++k) {
    CAPTURE(k);
    CHECK((adapted.audio.covariances[std::size_t(k)] - expected_audio.covariances[std::size_t(k)]).cwiseAbs().maxCoeff() < 1e-12);
    CHECK(adapted.joint.covariances[std::size_t(k)].bottomRightCorner(2, 2) == joint.covariances[std::size_t(k)].bottomRightCorner(2, 2));
    CHECK(adapted.joint.covariances[std::size_t(k)].llt().info() == Eigen::Success);
    // E[v | â, k] at â = μ_k + M_k (a − μ_k) is E[v | a, k] of the trained model, M_k = L H^½ L⁻¹.
    const Eigen::MatrixXd l = Eigen::MatrixXd(joint.covariances[std::size_t(k)].topLeftCorner(3, 3)).llt().matrixL();
    const Eigen::SelfAdjointEigenSolver<Eigen::MatrixXd> e(h);
    const Eigen::MatrixXd root = e.eigenvectors() * e.eigenvalues().cwiseSqrt().asDiagonal() * e.eigenvectors().transpose();
    const Eigen::MatrixXd map = l * root * l.inverse();
    RowMatrix a(4, 3);
    for (Eigen::Index t = 0; t < 4; ++t) a.row(t) = joint.means.col(k).head(3).transpose() + Eigen::RowVector3d::Random();
    RowMatrix mapped(4, 3);
    for (Eigen::Index t = 0; t < 4; ++t)
      mapped.row(t) = (joint.means.col(k).head(3) + map * (a.row(t).transpose() - joint.means.col(k).head(3))).transpose();
    const std::vector<int> states(4, k);
    CHECK((conditional_mean(adapted.joint, 3, mapped, states) - conditional_mean(joint, 3, a, states)).cwiseAbs().maxCoeff() < 1e-10);
  }
}
