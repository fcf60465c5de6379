#include "avmap/features/pitch.hpp"

#include "avmap/kernels/error.hpp"

#include <algorithm>
#include <cmath>

namespace avmap::features {

std::vector<Eigen::Index> frame_centres(Eigen::Index frames, double sample_rate, double frame_rate) {
  std::vector<Eigen::Index> c(std::size_t(std::max<Eigen::Index>(frames, 0)));
  for (Eigen::Index k = 0; k < frames; ++k) c[std::size_t(k)] = frame_centre(k, sample_rate, frame_rate);
  return c;
}

YinAnalyzer::YinAnalyzer(double sample_rate, const PitchOptions& o) : sample_rate_(sample_rate), options_(o) {
  if (!(o.min_f0 > 0.0 && o.max_f0 > o.min_f0 && o.max_f0 < sample_rate / 2.0))
    fail("yin_pitch: need 0 < min_f0 < max_f0 < fs/2, got {} and {}", o.min_f0, o.max_f0);
  tau_min_ = Eigen::Index(std::floor(sample_rate / o.max_f0));
  tau_max_ = Eigen::Index(std::ceil(sample_rate / o.min_f0));
  window_ = tau_max_;  // integration window W
  segment_.resize(std::size_t(window_ + tau_max_ + 2));
  d_.resize(std::size_t(tau_max_ + 2));
  dn_.resize(std::size_t(tau_max_ + 2));
}

bool YinAnalyzer::analyze(std::span<const double> view, Eigen::Index offset, Eigen::Index centre, double& f0, double& aperiodicity) {
  const auto n = Eigen::Index(view.size());
  const Eigen::Index start = begin(centre) - offset;
  for (std::size_t j = 0; j < segment_.size(); ++j) {
    const Eigen::Index i = start + Eigen::Index(j);
    segment_[j] = i >= 0 && i < n ? view[std::size_t(i)] : 0.0;
  }
  // Difference function and its cumulative-mean normalisation.
  d_[0] = 0.0;
  dn_[0] = 1.0;
  double running = 0.0;
  // Eight interleaved partial sums, added in a fixed order: the compiler vectorises them, and every
  // frame gets the same arithmetic.
  const double* x = segment_.data();
  const Eigen::Index blocked = window_ - window_ % 8;
  for (Eigen::Index tau = 1; tau <= tau_max_ + 1; ++tau) {
    double partial[8] = {};
    const double* y = x + tau;
    for (Eigen::Index j = 0; j < blocked; j += 8)
      for (int i = 0; i < 8; ++i) {
        const double diff = x[j + i] - y[j + i];
        partial[i] += diff * diff;
      }
    double s = ((partial[0] + partial[4]) + (partial[1] + partial[5])) + ((partial[2] + partial[6]) + (partial[3] + partial[7]));
    for (Eigen::Index j = blocked; j < window_; ++j) {
      const double diff = x[j] - y[j];
      s += diff * diff;
    }
    d_[std::size_t(tau)] = s;
    running += s;
    dn_[std::size_t(tau)] = running > 0.0 ? s * double(tau) / running : 1.0;
  }
  // First dip below the threshold, followed down to its local minimum.
  Eigen::Index best = -1;
  for (Eigen::Index tau = std::max<Eigen::Index>(tau_min_, 2); tau <= tau_max_; ++tau) {
    if (dn_[std::size_t(tau)] < options_.threshold) {
      while (tau + 1 <= tau_max_ && dn_[std::size_t(tau + 1)] < dn_[std::size_t(tau)]) ++tau;
      best = tau;
      break;
    }
  }
  if (best < 0) return false;
  // Parabolic interpolation of d' around the minimum.
  const double a = dn_[std::size_t(best - 1)], b = dn_[std::size_t(best)], c = dn_[std::size_t(best + 1)];
  const double denominator = a - 2.0 * b + c;
  const double shift = denominator > 0.0 ? 0.5 * (a - c) / denominator : 0.0;
  const double period = double(best) + std::clamp(shift, -1.0, 1.0);
  f0 = sample_rate_ / period;
  aperiodicity = b;
  return true;
}

PitchTrack yin_pitch(std::span<const double> samples, double sample_rate, std::span<const Eigen::Index> centres,
                     const PitchOptions& o) {
  YinAnalyzer yin(sample_rate, o);
  PitchTrack track;
  track.f0 = Eigen::VectorXd::Zero(Eigen::Index(centres.size()));
  track.aperiodicity = Eigen::VectorXd::Ones(Eigen::Index(centres.size()));
  track.voiced.assign(centres.size(), false);
  for (std::size_t f = 0; f < centres.size(); ++f)
    track.voiced[f] = yin.analyze(samples, 0, centres[f], track.f0(Eigen::Index(f)), track.aperiodicity(Eigen::Index(f)));
  return track;
}

double log_energy(const double* frame, Eigen::Index length) noexcept {
  double s = 0.0;
  for (Eigen::Index j = 0; j < length; ++j) s += frame[j] * frame[j];
  return std::log(s + 1e-10);
}

Eigen::VectorXd interpolate_unvoiced(const PitchTrack& track) {
  const Eigen::Index n = track.f0.size();
  Eigen::VectorXd out = track.f0;
  Eigen::Index previous = -1;
  for (Eigen::Index t = 0; t <= n; ++t) {
    if (t < n && !track.voiced[std::size_t(t)]) continue;
    // Fill (previous, t) between voiced frames previous and t.
    for (Eigen::Index u = previous + 1; u < t; ++u) {
      if (previous < 0 && t == n) out(u) = 0.0;
      else if (previous < 0) out(u) = track.f0(t);
      else if (t == n) out(u) = track.f0(previous);
      else out(u) = track.f0(previous) + (track.f0(t) - track.f0(previous)) * double(u - previous) / double(t - previous);
    }
    previous = t;
  }
  return out;
}

RowMatrix prosodic_features(ConstRowMatrixRef windowed, std::span<const double> samples, double sample_rate,
                            double frame_rate, const PitchOptions& pitch) {
  const Eigen::Index frames = windowed.rows();
  const std::vector<Eigen::Index> centres = frame_centres(frames, sample_rate, frame_rate);
  const PitchTrack track = yin_pitch(samples, sample_rate, centres, pitch);
  RowMatrix out(frames, 2);
  for (Eigen::Index t = 0; t < frames; ++t) out(t, 0) = log_energy(windowed.row(t).data(), windowed.cols());
  out.col(1) = interpolate_unvoiced(track);
  return out;
}

}  // namespace avmap::features
