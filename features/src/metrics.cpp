#include "avmap/features/metrics.hpp"

#include "avmap/kernels/error.hpp"

#include <cmath>
#include <limits>

namespace avmap::features {
namespace {
constexpr double kNaN = std::numeric_limits<double>::quiet_NaN();

struct Moments {
  Eigen::ArrayXd sum_p, sum_t, sum_pp, sum_tt, sum_pt, sum_err;
  double count = 0.0;
  explicit Moments(Eigen::Index k)
      : sum_p(Eigen::ArrayXd::Zero(k)), sum_t(sum_p), sum_pp(sum_p), sum_tt(sum_p), sum_pt(sum_p), sum_err(sum_p) {}
  void add(ConstRowMatrixRef p, ConstRowMatrixRef t) {
    // Accumulated about each sentence's truth mean for accuracy, then shifted.
    for (Eigen::Index r = 0; r < p.rows(); ++r) {
      const Eigen::ArrayXd a = p.row(r).transpose().array(), b = t.row(r).transpose().array();
      sum_p += a;
      sum_t += b;
      sum_pp += a * a;
      sum_tt += b * b;
      sum_pt += a * b;
      sum_err += (a - b).square();
    }
    count += double(p.rows());
  }
  Scores scores() const {
    const Eigen::ArrayXd mp = sum_p / count, mt = sum_t / count;
    const Eigen::ArrayXd vp = (sum_pp / count - mp * mp).max(0.0), vt = (sum_tt / count - mt * mt).max(0.0);
    const Eigen::ArrayXd cov = sum_pt / count - mp * mt;
    Scores s;
    s.nmse = (sum_err / count / vt).matrix();
    s.correlation = (cov / (vp * vt).sqrt()).matrix();
    // A variance within the rounding of its moments (recursive summation of n terms errs by at most about
    // n ε of their sum, and the difference of the two moments by a few times that) is a constant series:
    // a prediction that the rounding of a constant spreads by 1e-14 has no correlation to report.
    const double tolerance = 4.0 * count * std::numeric_limits<double>::epsilon();
    for (Eigen::Index i = 0; i < s.nmse.size(); ++i) {
      if (!(vt(i) > tolerance * sum_tt(i) / count)) s.nmse(i) = kNaN, s.correlation(i) = kNaN;
      if (!(vp(i) > tolerance * sum_pp(i) / count)) s.correlation(i) = kNaN;
    }
    return s;
  }
};
}  // namespace

Scores score(ConstRowMatrixRef predicted, ConstRowMatrixRef truth) {
  if (predicted.rows() != truth.rows() || predicted.cols() != truth.cols())
    fail("score: prediction is {}×{}, truth {}×{}", predicted.rows(), predicted.cols(), truth.rows(), truth.cols());
  if (truth.rows() == 0) fail("score: no frames");
  // Centre on the truth mean so that the moment sums do not cancel.
  const Eigen::RowVectorXd center = truth.colwise().mean();
  Moments m(truth.cols());
  m.add(predicted.rowwise() - center, truth.rowwise() - center);
  return m.scores();
}

Evaluation evaluate(const std::vector<RowMatrix>& predicted, const std::vector<RowMatrix>& truth, bool mean_filter) {
  if (predicted.size() != truth.size()) fail("evaluate: {} predictions for {} sentences", predicted.size(), truth.size());
  if (truth.empty()) fail("evaluate: no sentences");
  const Eigen::Index k = truth.front().cols();
  Evaluation e;
  // Pooled moments about the pooled truth mean.
  Eigen::RowVectorXd center = Eigen::RowVectorXd::Zero(k);
  double frames = 0.0;
  for (const auto& t : truth) {
    center += t.colwise().sum();
    frames += double(t.rows());
  }
  center /= frames;
  Moments pooled(k);
  e.sentence_mean.nmse = Eigen::VectorXd::Zero(k);
  e.sentence_mean.correlation = Eigen::VectorXd::Zero(k);
  for (std::size_t s = 0; s < truth.size(); ++s) {
    if (truth[s].cols() != k) fail("evaluate: sentence {} has {} dimensions, the first {}", s, truth[s].cols(), k);
    const RowMatrix p = mean_filter ? mean_filter3(predicted[s]) : predicted[s];
    e.per_sentence.push_back(score(p, truth[s]));
    pooled.add(p.rowwise() - center, truth[s].rowwise() - center);
    e.sentence_mean.nmse += e.per_sentence.back().nmse;
    e.sentence_mean.correlation += e.per_sentence.back().correlation;
  }
  e.sentence_mean.nmse /= double(truth.size());
  e.sentence_mean.correlation /= double(truth.size());
  e.pooled = pooled.scores();
  return e;
}

RowMatrix mean_filter3(ConstRowMatrixRef x) {
  RowMatrix out(x.rows(), x.cols());
  for (Eigen::Index t = 0; t < x.rows(); ++t) {
    const Eigen::Index first = std::max<Eigen::Index>(t - 1, 0), last = std::min<Eigen::Index>(t + 1, x.rows() - 1);
    out.row(t) = x.middleRows(first, last - first + 1).colwise().mean();
  }
  return out;
}

double roughness(const std::vector<RowMatrix>& trajectories) {
  double sum = 0.0;
  Eigen::Index count = 0;
  for (const auto& v : trajectories)
    for (Eigen::Index t = 1; t + 1 < v.rows(); ++t, ++count)
      sum += (v.row(t + 1) - 2.0 * v.row(t) + v.row(t - 1)).squaredNorm();
  return count ? sum / double(count) : 0.0;
}

}  // namespace avmap::features
