#include "avmap/features/metrics.hpp"

#include "avmap/features/synthetic.hpp"
#include "avmap/kernels/error.hpp"

#include <catch2/catch.hpp>

#include <cmath>

using namespace avmap;
using namespace avmap::features;

TEST_CASE("NMSE and correlation of known predictions", "[features][metrics]") {
  RowMatrix truth(6, 2);
  truth << 1, 0, 2, 1, 3, 0, 4, 1, 5, 0, 6, 1;
  const Scores perfect = score(truth, truth);
  CHECK(perfect.nmse.cwiseAbs().maxCoeff() < 1e-15);
  CHECK(perfect.correlation(0) == Approx(1.0));
  // Predicting the mean: NMSE 1, correlation undefined.
  RowMatrix mean = truth.colwise().mean().replicate(6, 1);
  const Scores flat = score(mean, truth);
  CHECK(flat.nmse(0) == Approx(1.0));
  CHECK(std::isnan(flat.correlation(0)));
  // A constant that rounding spreads by a few ulps (as a mixture's output for one state does) is constant too.
  RowMatrix long_truth(300, 1), noisy_constant(300, 1);
  for (Eigen::Index t = 0; t < 300; ++t) {
    long_truth(t, 0) = std::sin(0.1 * double(t));
    noisy_constant(t, 0) = 1.7 + (t % 3 == 0 ? 1.4e-14 : 0.0);
  }
  CHECK(std::isnan(score(noisy_constant, long_truth).correlation(0)));
  // … but a small real spread about a large offset (1e-5 of it, which the moments resolve) is not.
  const RowMatrix small_spread = (long_truth.array() * 1e-3 + 68.375).matrix();
  CHECK(score(small_spread, long_truth).correlation(0) == Approx(1.0));
  // An affine image has correlation ±1 whatever its scale.
  const RowMatrix flipped = (-3.0 * truth).array() + 7.0;
  CHECK(score(flipped, truth).correlation(0) == Approx(-1.0));
  CHECK(score(2.0 * truth, truth).correlation(1) == Approx(1.0));
  // NMSE by hand for dimension 0: error 0.5 everywhere, variance 35/12.
  const RowMatrix shifted = truth.array() + 0.5;
  CHECK(score(shifted, truth).nmse(0) == Approx(0.25 / (35.0 / 12.0)));
  CHECK_THROWS_AS(score(truth.topRows(3), truth), avmap::Error);
}

TEST_CASE("pooled scores weight every frame — the mean filter averages three frames", "[features][metrics]") {
  RowMatrix a(3, 1), b(5, 1);
  a << 0, 1, 2;
  b << 5, 6, 7, 8, 9;
  const RowMatrix pa = a.array() + 1.0, pb = b.array() - 1.0;
  const Evaluation e = evaluate({pa, pb}, {a, b});
  REQUIRE(e.per_sentence.size() == 2);
  // Pooled: squared error 1 on every frame over the variance of all 8 frames.
  Eigen::VectorXd all(8);
  all << 0, 1, 2, 5, 6, 7, 8, 9;
  const double variance = (all.array() - all.mean()).square().mean();
  CHECK(e.pooled.nmse(0) == Approx(1.0 / variance));
  CHECK(e.sentence_mean.nmse(0) == Approx(0.5 * (1.0 / (2.0 / 3.0) + 1.0 / 2.0)));
  RowMatrix x(4, 1);
  x << 0, 3, 6, 0;
  const RowMatrix f = mean_filter3(x);
  CHECK(f(0, 0) == Approx(1.5));
  CHECK(f(1, 0) == Approx(3.0));
  CHECK(f(2, 0) == Approx(3.0));
  CHECK(f(3, 0) == Approx(3.0));
}

TEST_CASE("the synthetic generator follows its circles and figure eight", "[features][synthetic]") {
  for (auto ratio : {SpeedRatio::one_to_one, SpeedRatio::two_to_one, SpeedRatio::one_to_two}) {
    SyntheticOptions o;
    o.ratio = ratio;
    o.noise = 0.0;
    o.sequences = 3;
    o.length = 150;
    const SyntheticSet s = make_synthetic(o);
    REQUIRE(s.audio.size() == 3);
    for (std::size_t q = 0; q < 3; ++q) {
      for (Eigen::Index t = 0; t < o.length; ++t) {
        const int c = s.circle[q][std::size_t(t)];
        const double r = s.audio[q].row(t).norm();
        CHECK(r == Approx(c == 0 ? o.inner_radius : o.outer_radius));
        // Video on the ellipse of its side: ((x ∓ A)/A)² + (y/B)² = 1.
        const double x = s.visual[q](t, 0), y = s.visual[q](t, 1);
        const double cx = c == 0 ? -o.ellipse_width : o.ellipse_width;
        CHECK(std::pow((x - cx) / o.ellipse_width, 2) + std::pow(y / o.ellipse_height, 2) == Approx(1.0));
        // Circles change only where the video passes the junction (0, 0).
        if (t > 0 && c != s.circle[q][std::size_t(t - 1)]) CHECK(std::abs(x) + std::abs(y) < 1e-12);
      }
    }
  }
  SyntheticOptions bad;
  bad.switch_probability = 2.0;
  CHECK_THROWS_AS(make_synthetic(bad), avmap::Error);
}

TEST_CASE("roughness is the mean squared second difference", "[features][metrics]") {
  RowMatrix line(4, 1), bent(3, 2);
  line << 0, 1, 2, 3;  // straight: no second difference
  bent << 0, 0, 1, 2, 0, 0;  // one second difference of (−2, −4): 20
  CHECK(roughness({line}) == 0.0);
  CHECK(roughness({bent}) == Approx(20.0));
  CHECK(roughness({line.leftCols(1), bent.leftCols(1)}) == Approx(4.0 / 3.0));  // (0 + 0 + 4) / 3 frames
  CHECK(roughness({RowMatrix(2, 1)}) == 0.0);
}
