#include "avmap/features/framing.hpp"

#include "avmap/kernels/error.hpp"

#include <cmath>
#include <numbers>

namespace avmap::features {

Eigen::Index window_length(double sample_rate, const FrameOptions& o) {
  const auto n = Eigen::Index(std::llround(o.window_hops * sample_rate / o.frame_rate / 2.0)) * 2;
  return std::max<Eigen::Index>(n, 2);
}

Eigen::Index frame_count(std::size_t samples, double sample_rate, double frame_rate) {
  return std::max<Eigen::Index>(1, Eigen::Index(std::llround(double(samples) / sample_rate * frame_rate)));
}

Eigen::VectorXd hamming_window(Eigen::Index length) {
  Eigen::VectorXd w(length);
  for (Eigen::Index n = 0; n < length; ++n)
    w(n) = length == 1 ? 1.0 : 0.54 - 0.46 * std::cos(2.0 * std::numbers::pi * double(n) / double(length - 1));
  return w;
}

Eigen::Index frame_centre(Eigen::Index k, double sample_rate, double frame_rate) {
  return Eigen::Index(std::llround(double(k) * sample_rate / frame_rate));
}

Eigen::Index frame_start(Eigen::Index k, double sample_rate, const FrameOptions& o) {
  return frame_centre(k, sample_rate, o.frame_rate) - window_length(sample_rate, o) / 2;
}

void frame_at(std::span<const double> view, Eigen::Index offset, Eigen::Index k, double sample_rate, const FrameOptions& o,
              const Eigen::VectorXd& window, double* out) {
  const auto n = Eigen::Index(view.size());
  auto at = [&](Eigen::Index i) {
    i -= offset;
    return i >= 0 && i < n ? view[std::size_t(i)] : 0.0;
  };
  const Eigen::Index start = frame_start(k, sample_rate, o);
  for (Eigen::Index j = 0; j < window.size(); ++j) {
    const Eigen::Index i = start + j;
    out[j] = (at(i) - o.preemphasis * at(i - 1)) * window(j);
  }
}

RowMatrix frame_signal(std::span<const double> samples, double sample_rate, Eigen::Index frames, const FrameOptions& o) {
  if (!(sample_rate > 0.0) || !(o.frame_rate > 0.0) || !(o.window_hops > 0.0))
    fail("frame_signal: sample rate, frame rate and window length must be positive");
  if (frames < 1) fail("frame_signal: at least one frame is needed, got {}", frames);
  const Eigen::Index length = window_length(sample_rate, o);
  const Eigen::VectorXd window = o.hamming ? hamming_window(length) : Eigen::VectorXd::Ones(length);
  RowMatrix out(frames, length);
  for (Eigen::Index k = 0; k < frames; ++k) frame_at(samples, 0, k, sample_rate, o, window, out.row(k).data());
  return out;
}

}  // namespace avmap::features
