// MAP adaptation of the means: τ → ∞ leaves the model unchanged, τ = 0 gives
// the ML means of one EM step, the MAP objective never decreases, shifted
// data pull the means; a mapper's joint model follows its audio means.
#include "avmap/hmm/map_adaptation.hpp"

#include "avmap/features/synthetic.hpp"
#include "avmap/hmm/baum_welch.hpp"
#include "avmap/kernels/error.hpp"
#include "test_support.hpp"

#include <catch2/catch.hpp>

#include <random>

using namespace avmap;
using namespace avmap::hmm;

TEST_CASE("MAP means: the prior weight spans the trained and the ML means", "[hmm][map]") {
  const CovarianceType covariance = GENERATE(CovarianceType::full, CovarianceType::diagonal);
  CAPTURE(to_string(covariance));
  std::mt19937_64 rng(5);
  const GmmHmm model = test::random_model(3, 2, 3, covariance, rng, 3.0);
  RowMatrix frames = test::sample_set(model, 10, 300, rng).frames();
  frames.rowwise() += Eigen::RowVector3d(0.8, -0.5, 0.3);  // the new voice: shifted
  const SequenceSet data(frames, std::vector<Eigen::Index>(10, 300));

  MapOptions o;
  o.prior_weight = 1e12;  // τ → ∞: the trained means
  const MapResult fixed = map_means(model, data, o);
  CHECK((fixed.means - model.means).cwiseAbs().maxCoeff() < 1e-6);

  o.prior_weight = 0.0;  // τ = 0, one step: the posterior-weighted means under the trained model
  o.max_iterations = 1;
  const MapResult ml = map_means(model, data, o);
  const ComponentStatistics s = component_statistics(data, posteriors(model, data).components, CovarianceType::diagonal);
  CHECK((ml.means - s.means).cwiseAbs().maxCoeff() < 1e-12);
  CHECK(ml.iterations == 1);

  o.prior_weight = 10.0;
  o.max_iterations = 30;
  o.tolerance = 1e-10;
  const MapResult r = map_means(model, data, o);
  CHECK(r.decreases == 0);
  for (std::size_t i = 1; i < r.objectives.size(); ++i) CHECK(r.objectives[i] >= r.objectives[i - 1] - 1e-9 * std::abs(r.objectives[i - 1]));
  // With 3,000 frames against τ = 10 the means follow the shift.
  const Eigen::VectorXd moved = (r.means - model.means).rowwise().mean();
  CHECK(moved(0) == Approx(0.8).margin(0.1));
  CHECK(moved(1) == Approx(-0.5).margin(0.1));
  CHECK(moved(2) == Approx(0.3).margin(0.1));

  o.prior_weight = -1.0;
  CHECK_THROWS_WITH(map_means(model, data, o), Catch::Contains("prior weight τ must be ≥ 0"));
}

TEST_CASE("a mapper's joint model follows its adapted audio means", "[hmm][map]") {
  features::SyntheticOptions g;
  g.sequences = 8;
  const features::SyntheticSet train = features::make_synthetic(g);
  MapperOptions o;
  o.method = MappingMethod::lms;
  o.states = 4;
  const CrossModalHmm mapper = train_mapper(SequenceSet::concatenate(train.audio), SequenceSet::concatenate(train.visual), o);
  const Eigen::MatrixXd shifted = mapper.audio.means.colwise() + Eigen::Vector2d(0.5, -0.25);
  const CrossModalHmm adapted = with_audio_means(mapper, shifted);
  CHECK(adapted.audio.means == shifted);
  CHECK(adapted.joint.means.topRows(2) == shifted);
  CHECK(adapted.joint.means.bottomRows(2) == mapper.joint.means.bottomRows(2));
  // LMS-HMM's regression is kept, its offset follows: audio shifted with the means maps as before.
  RowMatrix audio = train.audio.front();
  const RowMatrix before = mapper.synthesize(audio);
  audio.rowwise() += Eigen::RowVector2d(0.5, -0.25);
  CHECK((adapted.synthesize(audio) - before).cwiseAbs().maxCoeff() < 1e-9);
  CHECK_THROWS_WITH(with_audio_means(mapper, Eigen::MatrixXd::Zero(3, 4)), Catch::Contains("3×4 audio means"));
}
