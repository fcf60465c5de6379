// The synthetic audio/visual data of Fu et al. 2005 §III (Fig. 1, adapted
// from Brand): 2-D "audio" on two concentric circles, 2-D "video" on a
// figure eight, frame-synchronous.
//
// Audio: counter-clockwise on the inner circle (radius r_in) or clockwise on
// the outer one (r_out), a = r (cos θ, ±sin θ). It can change circle only at
// θ ≡ 0, i.e. between P_a = (r_in, 0) and P_b = (r_out, 0).
// Video: with the inner circle, counter-clockwise on the left ellipse
// v = (−A + A cos φ, B sin φ); with the outer, clockwise on the right one
// v = (A − A cos φ, B sin φ); both pass the junction (0, 0) at φ ≡ 0.
// The video phase is φ = ratio · θ: 1:1 (ratio 1, one-to-one), 2:1 (video
// twice as fast, many-to-one), 1:2 (audio twice as fast, one-to-many). A
// switch happens with switch_probability each time both signals are at
// their switching points (every audio loop for 1:1 and 2:1, every second one
// for 1:2), so both trajectories stay continuous. Gaussian noise of standard
// deviation `noise` is added to every coordinate.
#pragma once

#include "avmap/kernels/linalg.hpp"

#include <cstdint>
#include <string_view>
#include <vector>

namespace avmap::features {

enum class SpeedRatio { one_to_one, two_to_one, one_to_two };
std::string_view to_string(SpeedRatio ratio) noexcept;  // "1:1", "2:1", "1:2"
SpeedRatio parse_speed_ratio(std::string_view text, std::string_view who);
double video_per_audio_speed(SpeedRatio ratio) noexcept;  // 1, 2, 1/2

struct SyntheticOptions {
  SpeedRatio ratio = SpeedRatio::one_to_one;
  int sequences = 20;
  int length = 200;            // frames per sequence
  int frames_per_loop = 20;    // audio frames per revolution
  double noise = 0.02;
  double switch_probability = 0.5;
  std::uint64_t seed = 1;
  double inner_radius = 1.0;
  double outer_radius = 2.0;
  double ellipse_width = 1.0;   // A, semi-axis along x
  double ellipse_height = 0.6;  // B, semi-axis along y
};

struct SyntheticSet {
  std::vector<RowMatrix> audio;      // per sequence, T×2
  std::vector<RowMatrix> visual;     // per sequence, T×2
  std::vector<std::vector<int>> circle;  // per frame: 0 inner/left, 1 outer/right
};

// Throws avmap::Error on non-positive sizes or radii, or a probability outside [0, 1].
SyntheticSet make_synthetic(const SyntheticOptions& options);

}  // namespace avmap::features
