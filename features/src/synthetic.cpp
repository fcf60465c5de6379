#include "avmap/features/synthetic.hpp"

#include "avmap/kernels/error.hpp"

#include <cmath>
#include <numbers>
#include <random>

namespace avmap::features {

std::string_view to_string(SpeedRatio ratio) noexcept {
  switch (ratio) {
    case SpeedRatio::one_to_one: return "1:1";
    case SpeedRatio::two_to_one: return "2:1";
    case SpeedRatio::one_to_two: return "1:2";
  }
  return "1:1";
}

SpeedRatio parse_speed_ratio(std::string_view text, std::string_view who) {
  if (text == "1:1") return SpeedRatio::one_to_one;
  if (text == "2:1") return SpeedRatio::two_to_one;
  if (text == "1:2") return SpeedRatio::one_to_two;
  fail("{}: unknown speed ratio '{}' (expected 1:1, 2:1 or 1:2)", who, text);
}

double video_per_audio_speed(SpeedRatio ratio) noexcept {
  switch (ratio) {
    case SpeedRatio::one_to_one: return 1.0;
    case SpeedRatio::two_to_one: return 2.0;
    case SpeedRatio::one_to_two: return 0.5;
  }
  return 1.0;
}

SyntheticSet make_synthetic(const SyntheticOptions& o) {
  if (o.sequences < 1 || o.length < 1 || o.frames_per_loop < 2)
    fail("make_synthetic: sequences, length and frames per loop must be positive (≥ 2 frames per loop)");
  if (!(o.inner_radius > 0.0 && o.outer_radius > o.inner_radius && o.ellipse_width > 0.0 && o.ellipse_height > 0.0))
    fail("make_synthetic: radii must satisfy 0 < inner < outer, ellipse axes > 0");
  if (!(o.switch_probability >= 0.0 && o.switch_probability <= 1.0) || !(o.noise >= 0.0))
    fail("make_synthetic: switch probability must be in [0, 1] and noise ≥ 0");
  std::mt19937_64 rng(o.seed);
  std::normal_distribution<double> normal;
  std::bernoulli_distribution flip(o.switch_probability);
  const double speed = video_per_audio_speed(o.ratio);
  // Frames between switching opportunities: both phases back at 0.
  const int cycle = o.frames_per_loop * (speed < 1.0 ? int(std::lround(1.0 / speed)) : 1);
  const double step = 2.0 * std::numbers::pi / o.frames_per_loop;
  SyntheticSet set;
  for (int s = 0; s < o.sequences; ++s) {
    RowMatrix audio(o.length, 2), visual(o.length, 2);
    std::vector<int> circle(std::size_t(o.length));
    int c = std::bernoulli_distribution(0.5)(rng) ? 1 : 0;
    int i = std::uniform_int_distribution<int>(0, cycle - 1)(rng);  // random starting phase
    for (int t = 0; t < o.length; ++t, i = (i + 1) % cycle) {
      if (i == 0 && t > 0 && flip(rng)) c = 1 - c;
      const double theta = step * i;
      const double phi = speed * theta;
      const double r = c == 0 ? o.inner_radius : o.outer_radius;
      const double sign = c == 0 ? 1.0 : -1.0;  // inner counter-clockwise, outer clockwise
      audio(t, 0) = r * std::cos(theta);
      audio(t, 1) = sign * r * std::sin(theta);
      const double a = o.ellipse_width, b = o.ellipse_height;
      visual(t, 0) = c == 0 ? -a + a * std::cos(phi) : a - a * std::cos(phi);
      visual(t, 1) = b * std::sin(phi);  // left: counter-clockwise, right: clockwise
      for (int k = 0; k < 2; ++k) {
        audio(t, k) += o.noise * normal(rng);
        visual(t, k) += o.noise * normal(rng);
      }
      circle[std::size_t(t)] = c;
    }
    set.audio.push_back(std::move(audio));
    set.visual.push_back(std::move(visual));
    set.circle.push_back(std::move(circle));
  }
  return set;
}

}  // namespace avmap::features
