// Constrained MLLR: statistics, the row-by-row M-step and the EM loop (cmllr.hpp).
#include "avmap/hmm/cmllr.hpp"

#include "avmap/hmm/baum_welch.hpp"
#include "avmap/kernels/error.hpp"
#include "avmap/kernels/kmeans.hpp"
#include "avmap/kernels/regularize.hpp"
#include "mean_em.hpp"

#include <Eigen/Cholesky>
#include <Eigen/LU>
#include <fmt/format.h>

#include <algorithm>
#include <cmath>
#include <numeric>

namespace avmap::hmm {
namespace {

// P_k = U_k⁻¹ and P_k μ_k of every component.
struct Precisions {
  std::vector<Eigen::MatrixXd> precision;  // K of d×d
  Eigen::MatrixXd weighted_means;          // d×K
  bool diagonal = false;
};

Precisions precisions_of(const GmmHmm& model) {
  Precisions p;
  p.diagonal = model.covariance == CovarianceType::diagonal;
  p.precision = model.component_precisions("CMLLR");
  p.weighted_means.resize(model.dim, model.components());
  for (int k = 0; k < model.components(); ++k) p.weighted_means.col(k) = p.precision[std::size_t(k)] * model.means.col(k);
  return p;
}

// W = [A b], d×(d+1).
Eigen::MatrixXd extended(const FeatureTransform& t) {
  Eigen::MatrixXd w(t.dim(), t.dim() + 1);
  w << t.matrix, t.offset;
  return w;
}

// The free entries of row i of W in `form` (the bias column is index d).
std::vector<int> free_entries(int i, int d, TransformForm form, const std::vector<int>& block_of, const std::vector<int>& block_start,
                              const std::vector<int>& blocks) {
  std::vector<int> f;
  switch (form) {
    case TransformForm::full:
      f.resize(std::size_t(d));
      std::iota(f.begin(), f.end(), 0);
      break;
    case TransformForm::block: {
      const int b = block_of[std::size_t(i)];
      for (int j = 0; j < blocks[std::size_t(b)]; ++j) f.push_back(block_start[std::size_t(b)] + j);
      break;
    }
    case TransformForm::diagonal: f.push_back(i); break;
    case TransformForm::bias: break;
  }
  f.push_back(d);
  return f;
}

// The bias form's closed form: (Σ_k n_k P_k) b = Σ_k P_k (n_k μ_k − A Σ_t γ x_t), A unchanged.
void maximize_bias(const GmmHmm& model, const Precisions& p, const CmllrStatistics& s, FeatureTransform& t) {
  const int d = model.dim;
  Eigen::MatrixXd lhs = Eigen::MatrixXd::Zero(d, d);
  Eigen::VectorXd rhs = Eigen::VectorXd::Zero(d);
  for (int k = 0; k < model.components(); ++k) {
    const double n = s.occupancy(k);
    if (n <= 0.0) continue;
    lhs += n * p.precision[std::size_t(k)];
    rhs += n * p.weighted_means.col(k) - p.precision[std::size_t(k)] * (t.matrix * s.first.col(k).head(d));
  }
  t.offset = kernels::cholesky(lhs, "CMLLR bias: the occupancy-weighted precision").solve(rhs);
}

}  // namespace

std::string_view to_string(TransformForm form) noexcept {
  switch (form) {
    case TransformForm::full: return "full";
    case TransformForm::block: return "block";
    case TransformForm::diagonal: return "diagonal";
    case TransformForm::bias: return "bias";
  }
  return "?";
}

TransformForm parse_transform_form(std::string_view text, std::string_view who) {
  for (TransformForm f : {TransformForm::full, TransformForm::block, TransformForm::diagonal, TransformForm::bias})
    if (text == to_string(f)) return f;
  if (text == "diag") return TransformForm::diagonal;
  fail("{}: unknown transform form '{}' (forms: full, block, diagonal, bias)", who, text);
}

FeatureTransform FeatureTransform::identity(Eigen::Index dim) {
  return {Eigen::MatrixXd::Identity(dim, dim), Eigen::VectorXd::Zero(dim)};
}

RowMatrix FeatureTransform::apply(ConstRowMatrixRef frames) const {
  if (frames.cols() != dim()) fail("feature transform: {}-dimensional frames for a {}-dimensional transform", frames.cols(), dim());
  RowMatrix out = multiply_rows(frames, matrix.transpose());  // a row's bits do not depend on the others (a stream's frame)
  out.rowwise() += offset.transpose();
  return out;
}

SequenceSet FeatureTransform::apply(const SequenceSet& data) const {
  return SequenceSet(apply(data.frames()), data.lengths(), "feature transform");
}

double FeatureTransform::log_abs_determinant() const { return std::log(std::abs(matrix.partialPivLu().determinant())); }

void validate(const FeatureTransform& t, Eigen::Index dim, std::string_view who) {
  if (t.matrix.rows() != dim || t.matrix.cols() != dim || t.offset.size() != dim)
    fail("{}: the feature transform is {}×{} with an offset of {}, the features have {} dimensions", who, t.matrix.rows(),
         t.matrix.cols(), t.offset.size(), dim);
  if (!t.matrix.allFinite() || !t.offset.allFinite()) fail("{}: the feature transform holds a NaN or infinite value", who);
  const Eigen::FullPivLU<Eigen::MatrixXd> lu(t.matrix);
  if (!lu.isInvertible()) fail("{}: the feature transform's matrix is singular", who);
}

void validate(const CmllrOptions& o, Eigen::Index dim, std::string_view who) {
  if (o.max_iterations < 1) fail("{}: CMLLR needs at least one iteration, got {}", who, o.max_iterations);
  if (!(o.tolerance >= 0.0)) fail("{}: CMLLR tolerance must be ≥ 0, got {}", who, o.tolerance);
  if (o.row_sweeps < 1) fail("{}: CMLLR needs at least one row sweep, got {}", who, o.row_sweeps);
  if (o.form == TransformForm::block && !o.blocks.empty()) {
    long total = 0;
    for (int b : o.blocks) {
      if (b < 1) fail("{}: CMLLR block sizes must be ≥ 1, got {}", who, b);
      total += b;
    }
    if (total != dim) fail("{}: CMLLR blocks cover {} dimensions, the features have {}", who, total, dim);
  } else if (o.form != TransformForm::block && !o.blocks.empty()) {
    fail("{}: CMLLR blocks are given for the '{}' form (they belong to 'block')", who, to_string(o.form));
  }
}

CmllrStatistics cmllr_statistics(const SequenceSet& data, const RowMatrix& posteriors, double posterior_threshold, int threads) {
  return cmllr_statistics(component_statistics(data, posteriors, CovarianceType::full, posterior_threshold, threads));
}

CmllrStatistics cmllr_statistics(const ComponentStatistics& c) {
  // The engine's weighted moments (occupancy, mean, full covariance), turned into s_k and S_k of ξ = [x; 1].
  const Eigen::Index d = c.means.rows(), k_count = c.means.cols();
  CmllrStatistics s;
  s.occupancy = c.occupancy;
  s.frames = c.occupancy.sum();
  s.first.resize(d + 1, k_count);
  s.second.resize(std::size_t(k_count));
  for (Eigen::Index k = 0; k < k_count; ++k) {
    const double n = c.occupancy(k);
    Eigen::VectorXd xi(d + 1);
    xi << c.means.col(k), 1.0;
    s.first.col(k) = n * xi;
    Eigen::MatrixXd second = n * xi * xi.transpose();
    second.topLeftCorner(d, d) += n * c.covariances[std::size_t(k)];
    s.second[std::size_t(k)] = std::move(second);
  }
  return s;
}

double cmllr_auxiliary(const GmmHmm& model, const CmllrStatistics& s, const FeatureTransform& t) {
  const Precisions p = precisions_of(model);
  const Eigen::MatrixXd w = extended(t);
  double q = s.frames * t.log_abs_determinant();
  for (int k = 0; k < model.components(); ++k) {
    if (s.occupancy(k) <= 0.0) continue;
    const Eigen::MatrixXd& pk = p.precision[std::size_t(k)];
    q -= 0.5 * (pk * w * s.second[std::size_t(k)] * w.transpose()).trace();
    q += p.weighted_means.col(k).dot(w * s.first.col(k));
  }
  return q;
}

void cmllr_maximize(const GmmHmm& model, const CmllrStatistics& s, const CmllrOptions& options, FeatureTransform& t) {
  const int d = model.dim;
  validate(t, d, "CMLLR");
  const Precisions p = precisions_of(model);
  if (options.form == TransformForm::bias) {
    maximize_bias(model, p, s, t);
    return;
  }
  const std::vector<int> blocks = options.form == TransformForm::block && !options.blocks.empty() ? options.blocks : std::vector<int>{d};
  std::vector<int> block_of(static_cast<std::size_t>(d), 0), block_start;
  for (int b = 0, at = 0; b < int(blocks.size()); at += blocks[std::size_t(b)], ++b) {
    block_start.push_back(at);
    for (int j = 0; j < blocks[std::size_t(b)]; ++j) block_of[std::size_t(at + j)] = b;
  }
  const int k_count = model.components();
  // G_i = Σ_k P_k(i,i) S_k: fixed by the statistics.
  std::vector<Eigen::MatrixXd> g(std::size_t(d), Eigen::MatrixXd::Zero(d + 1, d + 1));
  for (int k = 0; k < k_count; ++k) {
    if (s.occupancy(k) <= 0.0) continue;
    for (int i = 0; i < d; ++i) g[std::size_t(i)] += p.precision[std::size_t(k)](i, i) * s.second[std::size_t(k)];
  }
  Eigen::MatrixXd w = extended(t);
  for (int sweep = 0; sweep < options.row_sweeps; ++sweep) {
    Eigen::MatrixXd inverse = w.leftCols(d).partialPivLu().inverse();  // A⁻¹, kept by Sherman–Morrison within the sweep
    for (int i = 0; i < d; ++i) {
      // z_i = Σ_k [(P_k μ_k)_i s_k − S_k (Wᵀ P_k(:, i) − P_k(i,i) w_iᵀ)].
      Eigen::VectorXd z = Eigen::VectorXd::Zero(d + 1);
      for (int k = 0; k < k_count; ++k) {
        if (s.occupancy(k) <= 0.0) continue;
        z += p.weighted_means(i, k) * s.first.col(k);
        if (!p.diagonal) {
          const Eigen::MatrixXd& pk = p.precision[std::size_t(k)];
          const Eigen::VectorXd coupling = w.transpose() * pk.col(i) - pk(i, i) * w.row(i).transpose();
          z.noalias() -= s.second[std::size_t(k)] * coupling;
        }
      }
      const std::vector<int> f = free_entries(i, d, options.form, block_of, block_start, blocks);
      const Eigen::Index nf = Eigen::Index(f.size());
      Eigen::MatrixXd gf(nf, nf);
      Eigen::VectorXd zf(nf), cf(nf);
      for (Eigen::Index a = 0; a < nf; ++a) {
        zf(a) = z(f[std::size_t(a)]);
        cf(a) = f[std::size_t(a)] < d ? inverse(f[std::size_t(a)], i) : 0.0;  // row i of A⁻ᵀ
        for (Eigen::Index b = 0; b < nf; ++b) gf(a, b) = g[std::size_t(i)](f[std::size_t(a)], f[std::size_t(b)]);
      }
      const auto llt = kernels::try_cholesky(gf);
      if (!llt) continue;  // a row without enough statistics stays as it is
      const Eigen::VectorXd g1 = llt->solve(cf), g2 = llt->solve(zf);
      const double e1 = cf.dot(g1), e2 = cf.dot(g2), beta = s.frames;
      Eigen::VectorXd row;
      if (e1 <= 0.0) {
        row = g2;
      } else {
        const double root = std::sqrt(e2 * e2 + 4.0 * e1 * beta);
        const double alphas[2] = {(-e2 + root) / (2.0 * e1), (-e2 - root) / (2.0 * e1)};
        // Q_i along w = α g1 + g2 is β log|α e1 + e2| − ½ α² e1 + const.
        const auto q = [&](double a) { return beta * std::log(std::abs(a * e1 + e2)) - 0.5 * a * a * e1; };
        const double alpha = q(alphas[0]) >= q(alphas[1]) ? alphas[0] : alphas[1];
        row = alpha * g1 + g2;
      }
      Eigen::RowVectorXd next = Eigen::RowVectorXd::Zero(d + 1);
      for (Eigen::Index a = 0; a < nf; ++a) next(f[std::size_t(a)]) = row(a);
      // A⁻¹ after row i of A changes by δ: (A + e_i δᵀ)⁻¹ = A⁻¹ − A⁻¹ e_i δᵀ A⁻¹ / (1 + δᵀ A⁻¹ e_i).
      const Eigen::RowVectorXd delta = next.head(d) - w.row(i).head(d);
      const Eigen::VectorXd column = inverse.col(i);
      const Eigen::RowVectorXd left = delta * inverse;
      const double denominator = 1.0 + left(i);
      w.row(i) = next;
      if (std::abs(denominator) < 1e-12) inverse = w.leftCols(d).partialPivLu().inverse();
      else inverse -= column * left / denominator;
    }
  }
  t.matrix = w.leftCols(d);
  t.offset = w.col(d);
}

double adapted_log_likelihood(const GmmHmm& model, const SequenceSet& data, const FeatureTransform& t, int threads) {
  const std::vector<double> ll = score(model, t.apply(data), threads);
  return std::accumulate(ll.begin(), ll.end(), 0.0) + double(data.total_frames()) * t.log_abs_determinant();
}

CmllrResult estimate_cmllr(const GmmHmm& model, const SequenceSet& data, const CmllrOptions& options) {
  validate(model, "CMLLR");
  if (data.dim() != model.dim) fail("CMLLR: {}-dimensional features for a {}-dimensional model", data.dim(), model.dim);
  validate(options, model.dim, "CMLLR");
  CmllrResult r;
  r.transform = FeatureTransform::identity(model.dim);
  r.frames = data.total_frames();
  for (;;) {
    const Posteriors post = posteriors(model, r.transform.apply(data), options.threads);
    const double l = std::accumulate(post.log_likelihoods.begin(), post.log_likelihoods.end(), 0.0) +
                     double(data.total_frames()) * r.transform.log_abs_determinant();
    if (!std::isfinite(l)) fail("CMLLR: the adapted log-likelihood is not finite after {} iterations", r.iterations);
    if (!r.log_likelihoods.empty()) {
      const double previous = r.log_likelihoods.back();
      const double change = l - previous;
      r.log_likelihoods.push_back(l);
      if (change < -kLikelihoodSlack * std::abs(previous)) {
        ++r.decreases;
      } else if (change <= options.tolerance * std::abs(previous)) {
        r.converged = true;
        break;
      }
    } else {
      r.log_likelihoods.push_back(l);
    }
    if (r.iterations == options.max_iterations) break;
    const CmllrStatistics s = cmllr_statistics(data, post.components, options.posterior_threshold, options.threads);
    cmllr_maximize(model, s, options, r.transform);
    ++r.iterations;
  }
  return r;
}

std::vector<int> regression_classes(const GmmHmm& model, int count) {
  if (count < 1) fail("CMLLR: at least one regression class, got {}", count);
  const int k = std::min(count, model.components());
  if (k == 1) return std::vector<int>(std::size_t(model.components()), 0);
  const RowMatrix points = model.means.transpose();
  return kernels::kmeans(points, k, 0).labels;
}

GmmHmm model_space(const GmmHmm& model, const std::vector<FeatureTransform>& transforms, const std::vector<int>& classes) {
  if (int(classes.size()) != model.components()) fail("CMLLR: {} component classes for {} components", classes.size(), model.components());
  bool diagonal = model.covariance == CovarianceType::diagonal;
  for (const auto& t : transforms) diagonal = diagonal && t.matrix.isDiagonal(0.0);
  std::vector<Eigen::MatrixXd> inverses;
  for (const auto& t : transforms) inverses.push_back(t.matrix.inverse());
  GmmHmm m = model;
  m.covariance = diagonal ? CovarianceType::diagonal : CovarianceType::full;
  if (!diagonal) m.covariances.assign(std::size_t(model.components()), Eigen::MatrixXd());
  for (int k = 0; k < model.components(); ++k) {
    const int r = classes[std::size_t(k)];
    if (r < 0 || r >= int(transforms.size())) fail("CMLLR: component {} is in class {} of {}", k, r, transforms.size());
    const Eigen::MatrixXd& a = inverses[std::size_t(r)];
    m.means.col(k) = a * (model.means.col(k) - transforms[std::size_t(r)].offset);
    if (diagonal) {
      m.variances.col(k) = a.diagonal().array().square() * model.variances.col(k).array();
    } else {
      const Eigen::MatrixXd u = a * model.covariance_of(k) * a.transpose();
      m.covariances[std::size_t(k)] = 0.5 * (u + u.transpose());
    }
  }
  if (!diagonal) m.variances.resize(0, 0);
  return m;
}

CrossModalHmm with_class_transforms(const CrossModalHmm& mapper, const std::vector<FeatureTransform>& transforms,
                                    const std::vector<int>& classes) {
  if (int(classes.size()) != mapper.audio.components())
    fail("CMLLR: {} component classes for {} components", classes.size(), mapper.audio.components());
  std::vector<Eigen::MatrixXd> inverses, maps;
  for (const auto& t : transforms) {
    validate(t, mapper.audio_dim, "CMLLR: a class transform");
    inverses.push_back(t.matrix.inverse());
  }
  Eigen::MatrixXd means(mapper.audio_dim, mapper.audio.components());
  for (int k = 0; k < mapper.audio.components(); ++k) {
    const int r = classes[std::size_t(k)];
    if (r < 0 || r >= int(transforms.size())) fail("CMLLR: component {} is in class {} of {}", k, r, transforms.size());
    maps.push_back(inverses[std::size_t(r)]);
    means.col(k) = inverses[std::size_t(r)] * (mapper.audio.means.col(k) - transforms[std::size_t(r)].offset);
  }
  return with_audio_maps(mapper, maps, means);
}

Eigen::Index free_parameters(TransformForm form, Eigen::Index dim, const std::vector<int>& blocks) {
  switch (form) {
    case TransformForm::full: return dim * (dim + 1);
    case TransformForm::block: {
      Eigen::Index n = dim;
      for (int b : blocks) n += Eigen::Index(b) * b;
      return blocks.empty() ? dim * (dim + 1) : n;
    }
    case TransformForm::diagonal: return 2 * dim;
    case TransformForm::bias: return dim;
  }
  return dim * (dim + 1);
}

CmllrClassResult estimate_cmllr_classes(const GmmHmm& model, const SequenceSet& data, const std::vector<int>& classes,
                                        const CmllrOptions& options, double min_class_frames) {
  CmllrClassResult r;
  r.global = estimate_cmllr(model, data, options);
  r.classes = classes;
  if (int(classes.size()) != model.components()) fail("CMLLR: {} component classes for {} components", classes.size(), model.components());
  if (!(min_class_frames >= 0.0)) fail("CMLLR: a class's minimum frames must be ≥ 0, got {}", min_class_frames);
  const int count = classes.empty() ? 0 : *std::max_element(classes.begin(), classes.end()) + 1;
  r.transforms.assign(std::size_t(count), r.global.transform);
  r.class_frames.assign(std::size_t(count), 0.0);
  r.estimated.assign(std::size_t(count), 0);
  if (count <= 1) {
    r.log_likelihoods = {r.global.log_likelihoods.back()};
    r.converged = true;
    return r;
  }
  // The EM loop of MAP and MLLR (mean_em.hpp) over the model-space model: its posteriors, then each class's M-step.
  GmmHmm current = model_space(model, r.transforms, classes);
  detail::MeanEmOptions em{options.max_iterations, options.tolerance, options.posterior_threshold, options.threads};
  em.statistics = CovarianceType::full;
  const detail::MeanEmTrace t = detail::mean_em(
      current, data, em, "CMLLR: the adapted log-likelihood with classes", [](const GmmHmm&) { return 0.0; },
      [&](const ComponentStatistics& s, GmmHmm& m) {
        const CmllrStatistics all = cmllr_statistics(s);
        for (int c = 0; c < count; ++c) {
          // The class's own statistics: its components', the others' zero.
          CmllrStatistics own = all;
          own.frames = 0.0;
          for (int k = 0; k < model.components(); ++k) {
            if (classes[std::size_t(k)] == c) {
              own.frames += all.occupancy(k);
              continue;
            }
            own.occupancy(k) = 0.0;
            own.first.col(k).setZero();
            own.second[std::size_t(k)].setZero();
          }
          r.class_frames[std::size_t(c)] = own.frames;
          r.estimated[std::size_t(c)] = own.frames >= min_class_frames && own.frames > 0.0;
          if (r.estimated[std::size_t(c)]) cmllr_maximize(model, own, options, r.transforms[std::size_t(c)]);
          else r.transforms[std::size_t(c)] = r.global.transform;
        }
        m = model_space(model, r.transforms, classes);
      });
  r.log_likelihoods = t.objectives;
  r.iterations = t.iterations;
  r.converged = t.converged;
  r.decreases = t.decreases;
  return r;
}

}  // namespace avmap::hmm
