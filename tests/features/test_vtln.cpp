// VTLN (features/vtln.hpp): the warp of the frequency axis, the warp grid,
// features for many warps from one analysis (bit for bit the front end's at
// each warp), and the warp that undoes a voice with every frequency scaled.
#include "avmap/features/vtln.hpp"

#include "avmap/features/framing.hpp"

#include <catch2/catch.hpp>

#include <cmath>
#include <numbers>
#include <random>

using namespace avmap;
using namespace avmap::features;

namespace {

// A voiced vowel sequence at 16 kHz: a pulse train at `f0` through three
// two-pole resonators at formants `scale` × (F1, F2, F3), which move through
// three vowels; a shorter vocal tract is scale > 1.
std::vector<double> vowels(double scale, double f0, double seconds) {
  const double rate = 16000.0;
  const double formants[3][3] = {{730, 1090, 2440}, {270, 2290, 3010}, {300, 870, 2240}};  // /a/, /i/, /u/
  const double bandwidths[3] = {90, 110, 170};
  const auto n = std::size_t(seconds * rate);
  std::vector<double> out(n);
  double y1[3] = {0, 0, 0}, y2[3] = {0, 0, 0}, phase = 0.0;
  std::mt19937_64 rng(3);
  std::normal_distribution<double> noise;
  for (std::size_t i = 0; i < n; ++i) {
    const double t = double(i) / rate;
    const int vowel = int(t / 0.3) % 3;
    phase += f0 / rate;
    double x = phase >= 1.0 ? 1.0 : 0.0;
    if (phase >= 1.0) phase -= 1.0;
    x += 1e-3 * noise(rng);
    for (int k = 0; k < 3; ++k) {  // cascade of resonators
      const double r = std::exp(-std::numbers::pi * bandwidths[k] * scale / rate);
      const double theta = 2 * std::numbers::pi * formants[vowel][k] * scale / rate;
      const double y = (1 - r) * x + 2 * r * std::cos(theta) * y1[k] - r * r * y2[k];
      y2[k] = y1[k], y1[k] = y;
      x = y;
    }
    out[i] = 0.5 * x;
  }
  return out;
}

AudioFeatures features_of(const std::vector<double>& samples, const AudioFeatureOptions& o) {
  return compute_audio_features(samples, 16000.0, frame_count(samples.size(), 16000.0, o.framing.frame_rate), o);
}

}  // namespace

TEST_CASE("the VTLN warp is f/α below its cut-off, continuous, increasing, and keeps 0 and Nyquist", "[features][vtln]") {
  const double nyquist = 8000.0;
  for (double alpha : {0.8, 0.9, 1.1, 1.2}) {
    CAPTURE(alpha);
    CHECK(warp_frequency(0.0, alpha, nyquist) == 0.0);
    CHECK(warp_frequency(nyquist, alpha, nyquist) == Approx(nyquist).epsilon(1e-14));
    CHECK(warp_frequency(1000.0, alpha, nyquist) == Approx(1000.0 / alpha).epsilon(1e-15));
    const double cutoff = kWarpCutoff * std::min(1.0, alpha) * nyquist;
    CHECK(warp_frequency(cutoff * (1 + 1e-12), alpha, nyquist) == Approx(cutoff / alpha).epsilon(1e-9));
    double previous = -1.0;
    for (int k = 0; k <= 800; ++k) {
      const double phi = warp_frequency(10.0 * k, alpha, nyquist);
      CHECK(phi > previous);
      previous = phi;
    }
  }
  CHECK(warp_frequency(1234.5678, 1.0, nyquist) == 1234.5678);
  std::vector<double> lsf = {0.1, 0.5, 1.0, 2.0, 2.9, 3.1};
  const std::vector<double> same = lsf;
  warp_line_spectral_frequencies(lsf, 1.0);
  CHECK(lsf == same);
  warp_line_spectral_frequencies(lsf, 0.85);
  for (std::size_t i = 0; i < lsf.size(); ++i) {
    CHECK(lsf[i] > 0.0);
    CHECK(lsf[i] < std::numbers::pi);
    if (i > 0) CHECK(lsf[i] > lsf[i - 1]);
  }
  CHECK(lsf[1] == Approx(0.5 / 0.85));
}

TEST_CASE("the warp grid runs from low to high by step, 1 exactly on it", "[features][vtln]") {
  const std::vector<double> grid = warp_grid(0.80, 1.20, 0.02, "test");
  REQUIRE(grid.size() == 21);
  CHECK(grid.front() == 0.8);
  CHECK(grid[10] == 1.0);
  CHECK(grid.back() == 1.2);
  CHECK(warp_grid(1.0, 1.0, 0.1, "test") == std::vector<double>{1.0});
  CHECK_THROWS_WITH(warp_grid(1.2, 0.8, 0.02, "adapt"), Catch::Contains("adapt: the warp range [1.2, 0.8] is empty"));
  CHECK_THROWS_WITH(warp_grid(0.8, 1.2, 0.0, "adapt"), Catch::Contains("step must be positive"));
  CHECK_THROWS_WITH(warp_grid(0.3, 1.2, 0.1, "adapt"), Catch::Contains("warp factor 0.3 is outside [0.5, 2]"));
  CHECK_THROWS_WITH(validate_warp(std::nan(""), "adapt"), Catch::Contains("outside"));
}

TEST_CASE("features for any warp from one analysis are the front end's at that warp, bit for bit", "[features][vtln]") {
  const std::vector<double> samples = vowels(1.0, 120.0, 1.0);
  for (const Eigen::Index pcbf_fft : {Eigen::Index(0), Eigen::Index(2048)}) {  // PCBF sharing MFCC's FFT, and its own
    AudioFeatureOptions o;
    o.pcbf.fft_length = pcbf_fft;
    const Eigen::Index frames = frame_count(samples.size(), 16000.0, o.framing.frame_rate);
    const WarpableAudioFeatures warpable(samples, 16000.0, frames, o);
    for (double alpha : {1.0, 0.82, 0.94, 1.12, 1.2}) {
      CAPTURE(pcbf_fft, alpha);
      AudioFeatureOptions at = o;
      at.warp = alpha;
      const AudioFeatures direct = features_of(samples, at), reused = warpable.at(alpha);
      CHECK(reused.pp == direct.pp);
      CHECK(reused.lpc == direct.lpc);
      CHECK(reused.lsf == direct.lsf);
      CHECK(reused.mfcc == direct.mfcc);
      CHECK(reused.pcbf == direct.pcbf);
      // What the warp changes: the filterbanks and the LSFs, not the LPC coefficients or PP.
      const AudioFeatures plain = features_of(samples, o);
      CHECK(direct.lpc == plain.lpc);
      CHECK(direct.pp == plain.pp);
      CHECK((direct.mfcc == plain.mfcc) == (alpha == 1.0));
      CHECK((direct.lsf == plain.lsf) == (alpha == 1.0));
    }
  }
}

TEST_CASE("the warp that brings a voice with formants scaled by s nearest the reference is s", "[features][vtln]") {
  AudioFeatureOptions o;
  const AudioFeatures reference = features_of(vowels(1.0, 120.0, 1.8), o);
  for (const double s : {0.9, 1.12}) {
    CAPTURE(s);
    const std::vector<double> voice = vowels(s, 120.0, 1.8);
    const WarpableAudioFeatures warpable(voice, 16000.0, reference.pp.rows(), o);
    double best = 0.0, nearest = INFINITY;
    for (double alpha : warp_grid(0.80, 1.24, 0.02, "test")) {
      const AudioFeatures f = warpable.at(alpha);
      // The filterbanks' distance to the reference, frame by frame (the same vowels at the same times).
      const double d = (f.pcbf - reference.pcbf).squaredNorm() + (f.mfcc - reference.mfcc).squaredNorm();
      if (d < nearest) nearest = d, best = alpha;
    }
    CHECK(best == Approx(s).margin(0.021));
  }
}
