// Constrained MLLR: a known affine distortion undone in every form, the
// likelihood monotone per EM iteration, the row update's auxiliary function
// maximised (finite differences), and a mapper's accuracy recovered on
// distorted audio.
#include "avmap/hmm/cmllr.hpp"

#include "avmap/features/metrics.hpp"
#include "avmap/features/synthetic.hpp"
#include "avmap/hmm/baum_welch.hpp"
#include "avmap/hmm/cross_modal.hpp"
#include "avmap/kernels/error.hpp"
#include "adaptation_support.hpp"
#include "test_support.hpp"

#include <Eigen/Dense>
#include <catch2/catch.hpp>

#include <numeric>
#include <random>
#include <set>

using namespace avmap;
using namespace avmap::hmm;

namespace {

// A0 x + b0 on every frame: the "new speaker".
FeatureTransform distortion(int d, TransformForm form, std::mt19937_64& rng) {
  std::normal_distribution<double> normal;
  FeatureTransform t = FeatureTransform::identity(d);
  for (int i = 0; i < d; ++i) {
    t.offset(i) = normal(rng);
    if (form == TransformForm::bias) continue;
    for (int j = 0; j < d; ++j) {
      const bool free = form == TransformForm::full || i == j || (form == TransformForm::block && (i < 2) == (j < 2));
      if (free) t.matrix(i, j) += 0.3 * normal(rng);
    }
  }
  return t;
}

FeatureTransform inverse_of(const FeatureTransform& t) {
  FeatureTransform inv;
  inv.matrix = t.matrix.inverse();
  inv.offset = -inv.matrix * t.offset;
  return inv;
}

void check_monotone(const CmllrResult& r) {
  CHECK(r.decreases == 0);
  for (std::size_t i = 1; i < r.log_likelihoods.size(); ++i)
    CHECK(r.log_likelihoods[i] >= r.log_likelihoods[i - 1] - kLikelihoodSlack * std::abs(r.log_likelihoods[i - 1]));
  CHECK(r.iterations == int(r.log_likelihoods.size()) - 1);
}

}  // namespace

TEST_CASE("CMLLR undoes an affine distortion, in every form", "[hmm][cmllr]") {
  const auto [form, covariance] = GENERATE(std::pair{TransformForm::full, CovarianceType::full},
                                           std::pair{TransformForm::full, CovarianceType::diagonal},
                                           std::pair{TransformForm::block, CovarianceType::full},
                                           std::pair{TransformForm::diagonal, CovarianceType::diagonal},
                                           std::pair{TransformForm::bias, CovarianceType::full});
  CAPTURE(to_string(form), to_string(covariance));
  std::mt19937_64 rng(7);
  const GmmHmm model = test::random_model(4, 2, 3, covariance, rng, 3.0);
  const SequenceSet clean = test::sample_set(model, 20, 500, rng);
  const FeatureTransform distort = distortion(3, form, rng);
  const SequenceSet distorted = distort.apply(clean);

  CmllrOptions o;
  o.form = form;
  if (form == TransformForm::block) o.blocks = {2, 1};
  o.max_iterations = 50;
  o.tolerance = 1e-9;
  const CmllrResult r = estimate_cmllr(model, distorted, o);
  check_monotone(r);
  CHECK(r.converged);
  CHECK(r.frames == 10000);
  const FeatureTransform truth = inverse_of(distort);
  CHECK((r.transform.matrix - truth.matrix).cwiseAbs().maxCoeff() < 0.05);
  CHECK((r.transform.offset - truth.offset).cwiseAbs().maxCoeff() < 0.1);
  // The estimate is a maximum of L: at least as likely as the true inverse (which is in the form).
  const double found = adapted_log_likelihood(model, distorted, r.transform);
  CHECK(found == Approx(r.log_likelihoods.back()).epsilon(1e-12));
  CHECK(found >= adapted_log_likelihood(model, distorted, truth) - 1e-9 * std::abs(found));
  // The form's zeros are kept.
  for (int i = 0; i < 3; ++i)
    for (int j = 0; j < 3; ++j) {
      const bool free = form == TransformForm::full || (form != TransformForm::bias && i == j) ||
                        (form == TransformForm::block && (i < 2) == (j < 2));
      if (!free) CHECK(r.transform.matrix(i, j) == (i == j ? 1.0 : 0.0));
    }
  // The undistorted speaker is left (nearly) alone.
  const CmllrResult same = estimate_cmllr(model, clean, o);
  CHECK((same.transform.matrix - Eigen::MatrixXd::Identity(3, 3)).cwiseAbs().maxCoeff() < 0.05);
  CHECK(same.transform.offset.cwiseAbs().maxCoeff() < 0.05);
}

TEST_CASE("the CMLLR row update maximises the auxiliary function", "[hmm][cmllr]") {
  const CovarianceType covariance = GENERATE(CovarianceType::full, CovarianceType::diagonal);
  const TransformForm form = GENERATE(TransformForm::full, TransformForm::diagonal, TransformForm::bias);
  CAPTURE(to_string(covariance), to_string(form));
  std::mt19937_64 rng(11);
  const GmmHmm model = test::random_model(3, 2, 4, covariance, rng, 2.0);
  const SequenceSet data = distortion(4, TransformForm::full, rng).apply(test::sample_set(model, 4, 300, rng));
  const Posteriors post = posteriors(model, data);
  const CmllrStatistics s = cmllr_statistics(data, post.components);
  CHECK(s.frames == Approx(1200.0).epsilon(1e-9));

  CmllrOptions o;
  o.form = form;
  FeatureTransform t = FeatureTransform::identity(4);
  double q = cmllr_auxiliary(model, s, t);
  o.row_sweeps = 1;
  for (int sweep = 0; sweep < 100; ++sweep) {  // one sweep at a time: Q never decreases
    cmllr_maximize(model, s, o, t);
    const double next = cmllr_auxiliary(model, s, t);
    CHECK(next >= q - 1e-10 * std::abs(q));
    q = next;
  }
  // At the maximum: a zero gradient in every free entry and lower Q on either side.
  const double eps = 1e-5;
  for (int i = 0; i < 4; ++i)
    for (int j = 0; j <= 4; ++j) {
      const bool free = j == 4 || (form == TransformForm::full) || (form == TransformForm::diagonal && i == j);
      if (!free) continue;
      FeatureTransform plus = t, minus = t;
      (j < 4 ? plus.matrix(i, j) : plus.offset(i)) += eps;
      (j < 4 ? minus.matrix(i, j) : minus.offset(i)) -= eps;
      const double qp = cmllr_auxiliary(model, s, plus), qm = cmllr_auxiliary(model, s, minus);
      CAPTURE(i, j);
      CHECK(std::abs(qp - qm) / (2 * eps) < 1e-4 * s.frames);
      CHECK(qp <= q);
      CHECK(qm <= q);
    }
}

TEST_CASE("CMLLR on a mapper's audio model recovers its accuracy on distorted audio", "[hmm][cmllr]") {
  features::SyntheticOptions g;
  g.sequences = 15;
  const features::SyntheticSet train = features::make_synthetic(g);
  g.seed = 77;
  g.sequences = 6;
  const features::SyntheticSet test = features::make_synthetic(g);
  MapperOptions o;
  o.method = MappingMethod::lms;
  o.states = 8;
  o.initialization.seed = 3;
  const CrossModalHmm mapper = train_mapper(SequenceSet::concatenate(train.audio), SequenceSet::concatenate(train.visual), o);
  const SequenceSet audio = SequenceSet::concatenate(test.audio);
  FeatureTransform distort = FeatureTransform::identity(2);
  distort.matrix << 1.3, 0.4, -0.2, 0.8;
  distort.offset << 0.7, -0.5;
  const SequenceSet distorted = distort.apply(audio);

  const auto cc = [&](const SequenceSet& a) { return features::evaluate(mapper.synthesize(a), test.visual).pooled.correlation.mean(); };
  const double clean = cc(audio), unadapted = cc(distorted);
  CmllrOptions c;
  c.max_iterations = 50;
  const CmllrResult r = estimate_cmllr(mapper.audio, distorted, c);
  check_monotone(r);
  const double adapted = cc(r.transform.apply(distorted));
  CAPTURE(clean, unadapted, adapted);
  CHECK(unadapted < clean - 0.05);
  CHECK(adapted > clean - 0.01);
}

TEST_CASE("CMLLR refuses what cannot work", "[hmm][cmllr]") {
  std::mt19937_64 rng(3);
  const GmmHmm model = test::random_model(2, 1, 3, CovarianceType::full, rng);
  const SequenceSet data = test::sample_set(model, 2, 50, rng);
  CmllrOptions o;
  o.form = TransformForm::block;
  o.blocks = {2, 2};
  CHECK_THROWS_WITH(estimate_cmllr(model, data, o), Catch::Contains("blocks cover 4 dimensions, the features have 3"));
  o.form = TransformForm::full;
  CHECK_THROWS_WITH(estimate_cmllr(model, data, o), Catch::Contains("belong to 'block'"));
  o.blocks.clear();
  o.max_iterations = 0;
  CHECK_THROWS_WITH(estimate_cmllr(model, data, o), Catch::Contains("at least one iteration"));
  CHECK_THROWS_WITH(parse_transform_form("affine", "--form"), Catch::Contains("forms: full, block, diagonal, bias"));
  FeatureTransform singular = FeatureTransform::identity(3);
  singular.matrix(2, 2) = 0.0;
  CHECK_THROWS_WITH(validate(singular, 3, "x.npz"), Catch::Contains("x.npz: the feature transform's matrix is singular"));
  CHECK_THROWS_WITH(validate(FeatureTransform::identity(2), 3, "x.npz"), Catch::Contains("the features have 3 dimensions"));
}

TEST_CASE("CMLLR with regression classes recovers a transform per class, and one class is the global transform",
          "[hmm][cmllr][classes]") {
  const CovarianceType covariance = GENERATE(CovarianceType::full, CovarianceType::diagonal);
  CAPTURE(to_string(covariance));
  std::mt19937_64 rng(21);
  const GmmHmm model = test::random_model(4, 1, 3, covariance, rng, 5.0);
  const std::vector<int> classes = {0, 0, 1, 1};
  // The new voice: class 0's components seen through one transform, class 1's through another.
  FeatureTransform t0 = FeatureTransform::identity(3), t1 = FeatureTransform::identity(3);
  t0.matrix.diagonal() << 1.3, 0.8, 1.1;
  t0.offset << 0.5, -0.3, 0.2;
  t1.matrix.diagonal() << 0.7, 1.25, 0.9;
  t1.offset << -0.6, 0.4, 0.1;
  const GmmHmm voice = model_space(model, {t0, t1}, classes);
  CHECK(voice.covariance == covariance);  // diagonal transforms keep a diagonal model diagonal
  const SequenceSet data = test::sample_set(voice, 20, 300, rng);
  CmllrOptions o;
  o.form = TransformForm::diagonal;
  o.max_iterations = 60;
  o.tolerance = 1e-10;
  const CmllrClassResult r = estimate_cmllr_classes(model, data, classes, o, 50.0);
  REQUIRE(r.transforms.size() == 2);
  CHECK(r.estimated == std::vector<char>{1, 1});
  CHECK(r.decreases == 0);
  CHECK(r.global.decreases == 0);
  for (std::size_t i = 1; i < r.log_likelihoods.size(); ++i)
    CHECK(r.log_likelihoods[i] >= r.log_likelihoods[i - 1] - 1e-9 * std::abs(r.log_likelihoods[i - 1]));
  CHECK(r.log_likelihoods.front() == Approx(r.global.log_likelihoods.back()).epsilon(1e-10));
  CHECK(r.log_likelihoods.back() > r.global.log_likelihoods.back());
  CHECK((r.transforms[0].matrix - t0.matrix).cwiseAbs().maxCoeff() < 0.06);
  CHECK((r.transforms[1].matrix - t1.matrix).cwiseAbs().maxCoeff() < 0.06);
  CHECK((r.transforms[0].offset - t0.offset).cwiseAbs().maxCoeff() < 0.15);
  CHECK((r.transforms[1].offset - t1.offset).cwiseAbs().maxCoeff() < 0.15);
  // In model space the likelihood is CMLLR's, Jacobian included.
  CHECK(test::total_log_likelihood(model_space(model, {r.global.transform}, {0, 0, 0, 0}), data) ==
        Approx(adapted_log_likelihood(model, data, r.global.transform, 1)).epsilon(1e-10));
  // One class is the global transform; a class below the minimum occupancy keeps it.
  const CmllrClassResult one = estimate_cmllr_classes(model, data, {0, 0, 0, 0}, o, 0.0);
  CHECK(one.transforms.front().matrix == one.global.transform.matrix);
  const CmllrClassResult starved = estimate_cmllr_classes(model, data, classes, o, 1e9);
  CHECK(starved.estimated == std::vector<char>{0, 0});
  CHECK(starved.transforms[1].matrix == starved.global.transform.matrix);
  // k-means of the means: every class holds a component.
  const std::vector<int> found = regression_classes(model, 2);
  CHECK(std::set<int>(found.begin(), found.end()) == std::set<int>{0, 1});
  CHECK(regression_classes(model, 9).size() == 4);
}

TEST_CASE("a mapper with class transforms reads each component's audio through its class's transform", "[hmm][cmllr][classes]") {
  std::mt19937_64 rng(22);
  const GmmHmm joint = test::random_model(2, 1, 5, CovarianceType::full, rng, 3.0);
  const CrossModalHmm mapper = test::joint_mapper(joint, 3);
  FeatureTransform t0 = FeatureTransform::identity(3), t1 = FeatureTransform::identity(3);
  t0.matrix << 1.2, 0.1, 0.0, 0.0, 0.9, 0.2, 0.1, 0.0, 1.1;
  t0.offset << 0.3, -0.2, 0.5;
  t1.matrix.diagonal() << 0.8, 1.3, 1.05;
  t1.offset << -0.4, 0.1, 0.0;
  const std::vector<FeatureTransform> t = {t0, t1};
  const CrossModalHmm adapted = with_class_transforms(mapper, t, {0, 1});
  for (int k = 0; k < 2; ++k) {
    CAPTURE(k);
    RowMatrix x = RowMatrix::Random(5, 3);
    const RowMatrix seen = t[std::size_t(k)].apply(x);
    const std::vector<int> states(5, k);
    CHECK((conditional_mean(adapted.joint, 3, x, states) - conditional_mean(joint, 3, seen, states)).cwiseAbs().maxCoeff() < 1e-10);
  }
}
