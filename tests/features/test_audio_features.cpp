// LPC and LSF: properties, and agreement with SPTK's command-line tools on
// real speech (tests named "sptk …", selected by `ctest -R sptk`).
#include "avmap/features/framing.hpp"
#include "avmap/features/lpc.hpp"
#include "avmap/features/spectral.hpp"
#include "avmap/features/pitch.hpp"

#include "avmap/io/audio.hpp"
#include "avmap/io/files.hpp"
#include "test_support.hpp"

#include <catch2/catch.hpp>
#include <fmt/format.h>

#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <fstream>
#include <numbers>

using namespace avmap;
using namespace avmap::features;

namespace {
const char* kSpeech = "/usr/share/pocketsphinx/test/data/librivox/sense_and_sensibility_01_austen_64kb-0870.wav";
constexpr int kOrder = 12;

// Frames of real speech, rounded to float32 as they go through SPTK.
RowMatrix speech_frames() {
  const io::Audio audio = io::read_audio(kSpeech, 16000.0);
  RowMatrix frames = frame_signal(audio.samples, audio.sample_rate,
                                  frame_count(audio.samples.size(), audio.sample_rate, 60.0), FrameOptions{});
  return frames.cast<float>().cast<double>();
}

void write_floats(const std::filesystem::path& path, const RowMatrix& m) {
  const Eigen::Matrix<float, Eigen::Dynamic, Eigen::Dynamic, Eigen::RowMajor> f = m.cast<float>();
  io::write_file_atomically(path, std::string_view(reinterpret_cast<const char*>(f.data()), sizeof(float) * std::size_t(f.size())));
}

RowMatrix read_floats(const std::filesystem::path& path, Eigen::Index columns) {
  const std::string bytes = io::read_file(path);
  const Eigen::Index n = Eigen::Index(bytes.size() / sizeof(float));
  REQUIRE(n % columns == 0);
  Eigen::Map<const Eigen::Matrix<float, Eigen::Dynamic, Eigen::Dynamic, Eigen::RowMajor>> m(
      reinterpret_cast<const float*>(bytes.data()), n / columns, columns);
  return m.cast<double>();
}

void run(const std::string& command) {
  INFO(command);
  REQUIRE(std::system(command.c_str()) == 0);
}
}  // namespace

TEST_CASE("Levinson-Durbin solves the normal equations", "[features][lpc]") {
  std::mt19937_64 rng(71);
  std::normal_distribution<double> normal;
  std::vector<double> x(800);
  for (std::size_t n = 2; n < x.size(); ++n) x[n] = 1.3 * x[n - 1] - 0.6 * x[n - 2] + normal(rng);
  std::vector<double> r(kOrder + 1), a(kOrder);
  autocorrelation(x, r);
  const double error = levinson_durbin(r, a);
  REQUIRE(error > 0.0);
  // Σ_j a_j r_|i−j| = −r_i for i = 1…p, and E = r_0 + Σ a_j r_j.
  for (int i = 1; i <= kOrder; ++i) {
    double s = r[std::size_t(i)];
    for (int j = 1; j <= kOrder; ++j) s += a[std::size_t(j - 1)] * r[std::size_t(std::abs(i - j))];
    CHECK(std::abs(s) < 1e-9 * r[0]);
  }
  double e = r[0];
  for (int j = 1; j <= kOrder; ++j) e += a[std::size_t(j - 1)] * r[std::size_t(j)];
  CHECK(error == Approx(e).epsilon(1e-10));
  CHECK(a[0] == Approx(-1.3).margin(0.1));
  std::vector<double> silent(kOrder + 1, 0.0);
  CHECK(levinson_durbin(silent, a) == 0.0);
  CHECK(a[3] == 0.0);
}

TEST_CASE("LSFs are ordered in (0, π) and convert back to the same LPC", "[features][lpc]") {
  const RowMatrix frames = speech_frames();
  for (int order : {kOrder, 11, 2, 1}) {
    RowMatrix lpc(frames.rows(), order);
    Eigen::VectorXd gain(frames.rows());
    linear_prediction(frames, order, lpc, gain);
    int checked = 0;
    for (Eigen::Index t = 0; t < frames.rows(); t += 7) {
      if (!(gain(t) > 1e-6)) continue;
      std::vector<double> lsf(static_cast<std::size_t>(order)), back(static_cast<std::size_t>(order));
      REQUIRE(line_spectral_frequencies({lpc.row(t).data(), std::size_t(order)}, lsf));
      for (int i = 0; i < order; ++i) {
        CHECK(lsf[std::size_t(i)] > 0.0);
        CHECK(lsf[std::size_t(i)] < std::numbers::pi);
        if (i > 0) CHECK(lsf[std::size_t(i)] > lsf[std::size_t(i - 1)]);
      }
      lsf_to_lpc(lsf, back);
      for (int i = 0; i < order; ++i) CHECK(back[std::size_t(i)] == Approx(lpc(t, i)).margin(1e-9));
      ++checked;
    }
    CHECK(checked > 20);
  }
  // A(z) = 1: LSFs at kπ/(p+1).
  std::vector<double> flat(4, 0.0), lsf(4);
  REQUIRE(line_spectral_frequencies(flat, lsf));
  for (int i = 0; i < 4; ++i) CHECK(lsf[std::size_t(i)] == Approx((i + 1) * std::numbers::pi / 5.0));
}

TEST_CASE("sptk: LPC agrees with SPTK lpc on real speech", "[features][lpc][sptk]") {
  const RowMatrix frames = speech_frames();
  const auto dir = test::temp_dir("sptk_lpc");
  write_floats(dir / "frames.f32", frames);
  run(fmt::format("sptk lpc -l {} -m {} < {} > {}", frames.cols(), kOrder, (dir / "frames.f32").string(),
                  (dir / "lpc.f32").string()));
  const RowMatrix sptk = read_floats(dir / "lpc.f32", kOrder + 1);
  REQUIRE(sptk.rows() == frames.rows());
  RowMatrix lpc(frames.rows(), kOrder);
  Eigen::VectorXd gain(frames.rows());
  linear_prediction(frames, kOrder, lpc, gain);
  int compared = 0;
  double worst = 0.0, worst_gain = 0.0;
  for (Eigen::Index t = 0; t < frames.rows(); ++t) {
    if (!(gain(t) > 1e-4)) continue;  // near-silence: both ill-conditioned
    worst = std::max(worst, (lpc.row(t) - sptk.row(t).tail(kOrder)).cwiseAbs().maxCoeff());
    worst_gain = std::max(worst_gain, std::abs(gain(t) - sptk(t, 0)) / gain(t));
    ++compared;
  }
  INFO("frames compared " << compared << ", worst coefficient difference " << worst << ", worst relative gain difference " << worst_gain);
  CHECK(compared > 100);
  CHECK(worst < 1e-5);  // measured 3.3e-7: float32 I/O of SPTK
  CHECK(worst_gain < 1e-6);  // measured 5.7e-8
}

TEST_CASE("sptk: LSF agrees with SPTK lpc2lsp on real speech", "[features][lpc][sptk]") {
  const RowMatrix frames = speech_frames();
  const auto dir = test::temp_dir("sptk_lsf");
  write_floats(dir / "frames.f32", frames);
  run(fmt::format("sptk lpc -l {} -m {} < {} > {}", frames.cols(), kOrder, (dir / "frames.f32").string(),
                  (dir / "lpc.f32").string()));
  run(fmt::format("sptk lpc2lsp -m {} -o 0 < {} > {}", kOrder, (dir / "lpc.f32").string(), (dir / "lsf.f32").string()));
  const RowMatrix sptk_lpc = read_floats(dir / "lpc.f32", kOrder + 1);
  const RowMatrix sptk_lsf = read_floats(dir / "lsf.f32", kOrder + 1);
  REQUIRE(sptk_lsf.rows() == sptk_lpc.rows());
  int compared = 0;
  double worst = 0.0;
  for (Eigen::Index t = 0; t < sptk_lpc.rows(); ++t) {
    if (!(sptk_lpc(t, 0) > 1e-4)) continue;
    std::vector<double> a(sptk_lpc.row(t).tail(kOrder).data(), sptk_lpc.row(t).tail(kOrder).data() + kOrder);
    std::vector<double> lsf(kOrder);
    REQUIRE(line_spectral_frequencies(a, lsf));
    for (int i = 0; i < kOrder; ++i) worst = std::max(worst, std::abs(lsf[std::size_t(i)] - sptk_lsf(t, i + 1)));
    ++compared;
  }
  INFO("frames compared " << compared << ", worst LSF difference " << worst << " rad");
  CHECK(compared > 100);
  CHECK(worst < 5e-5);  // measured 8.6e-6 rad: SPTK's root interpolation stops at 1e-6
}

TEST_CASE("sptk: MFCC agrees with SPTK mfcc on real speech", "[features][mfcc][sptk]") {
  // Raw frames; SPTK pre-emphasises (y_0 = (1 − α) x_0, y_n = x_n − α x_{n−1}) and windows each one.
  const io::Audio audio = io::read_audio(kSpeech, 16000.0);
  FrameOptions raw;
  raw.preemphasis = 0.0;
  raw.hamming = false;
  const RowMatrix frames = frame_signal(audio.samples, audio.sample_rate,
                                        frame_count(audio.samples.size(), audio.sample_rate, 60.0), raw)
                               .cast<float>()
                               .cast<double>();
  const auto dir = test::temp_dir("sptk_mfcc");
  write_floats(dir / "frames.f32", frames);
  // SPTK's input scale: 16-bit integers.
  run(fmt::format("sptk sopr -m 32768 < {} | sptk mfcc -l {} -m 12 -n 20 -c 22 -a 0.97 -s 16 > {}",
                  (dir / "frames.f32").string(), frames.cols(), (dir / "mfcc.f32").string()));
  const RowMatrix sptk = read_floats(dir / "mfcc.f32", 12);
  REQUIRE(sptk.rows() == frames.rows());
  RowMatrix windowed = 32768.0 * frames;
  const Eigen::VectorXd window = hamming_window(frames.cols());
  for (Eigen::Index t = 0; t < windowed.rows(); ++t) {
    for (Eigen::Index n = windowed.cols() - 1; n > 0; --n) windowed(t, n) -= 0.97 * windowed(t, n - 1);
    windowed(t, 0) *= 1.0 - 0.97;
    windowed.row(t) = windowed.row(t).cwiseProduct(window.transpose());
  }
  const RowMatrix ours = mfcc(windowed, 16000.0);
  double worst = 0.0;
  for (Eigen::Index t = 0; t < ours.rows(); ++t)
    worst = std::max(worst, (ours.row(t) - sptk.row(t)).cwiseAbs().maxCoeff() / (1.0 + sptk.row(t).cwiseAbs().maxCoeff()));
  INFO("worst relative MFCC difference " << worst);
  CHECK(worst < 1e-6);  // measured 5.5e-8: float32 I/O
}

TEST_CASE("YIN finds the F0 of a harmonic tone and calls silence unvoiced", "[features][pitch]") {
  const double fs = 16000.0;
  for (double f0 : {80.0, 150.0, 233.0}) {
    std::vector<double> x(8000, 0.0);
    for (std::size_t n = 4000; n < x.size(); ++n)
      for (int h = 1; h <= 5; ++h) x[n] += std::sin(2 * std::numbers::pi * f0 * h * double(n) / fs) / h;
    const std::vector<Eigen::Index> centres = {1000, 6000};
    const PitchTrack t = yin_pitch(x, fs, centres);
    CHECK_FALSE(t.voiced[0]);
    REQUIRE(t.voiced[1]);
    CHECK(t.f0(1) == Approx(f0).epsilon(0.005));
  }
  PitchTrack gaps;
  gaps.f0 = Eigen::VectorXd::Zero(6);
  gaps.voiced = {false, true, false, false, true, false};
  gaps.f0(1) = 100.0;
  gaps.f0(4) = 130.0;
  const Eigen::VectorXd filled = interpolate_unvoiced(gaps);
  CHECK(filled(0) == 100.0);
  CHECK(filled(2) == Approx(110.0));
  CHECK(filled(3) == Approx(120.0));
  CHECK(filled(5) == 130.0);
}

TEST_CASE("sptk: F0 agrees with SPTK pitch (SWIPE' and RAPT) on real speech", "[features][pitch][sptk]") {
  const io::Audio audio = io::read_audio(kSpeech, 16000.0);
  const auto dir = test::temp_dir("sptk_pitch");
  write_floats(dir / "wave.f32", (32768.0 * Eigen::Map<const Eigen::RowVectorXd>(audio.samples.data(), Eigen::Index(audio.samples.size()))).eval());
  PitchOptions o;
  o.min_f0 = 60.0;
  o.max_f0 = 240.0;
  for (int algorithm : {1, 0}) {
    INFO((algorithm == 1 ? "SWIPE'" : "RAPT"));
    const auto out = dir / fmt::format("f0_{}.f32", algorithm);
    run(fmt::format("sptk pitch -a {} -s 16 -p 80 -L 60 -H 240 -o 1 < {} > {}", algorithm, (dir / "wave.f32").string(), out.string()));
    const RowMatrix reference = read_floats(out, 1);
    std::vector<Eigen::Index> centres;
    for (Eigen::Index i = 0; i < reference.rows(); ++i) centres.push_back(80 * i);
    const PitchTrack ours = yin_pitch(audio.samples, 16000.0, centres, o);
    int agree = 0, both = 0, gross = 0;
    double relative = 0.0;
    for (Eigen::Index i = 0; i < reference.rows(); ++i) {
      const bool v = ours.voiced[std::size_t(i)], r = reference(i, 0) > 0.0;
      agree += v == r;
      if (v && r) {
        ++both;
        const double e = std::abs(ours.f0(i) - reference(i, 0)) / reference(i, 0);
        if (e > 0.2) ++gross;
        else relative += e;
      }
    }
    const double agreement = double(agree) / double(reference.rows());
    const double mean_error = relative / double(both - gross);
    INFO("voicing agreement " << agreement << ", frames voiced in both " << both << ", gross errors " << gross
                              << ", mean relative error " << mean_error);
    CHECK(both > 400);
    CHECK(agreement > 0.8);              // measured 0.876 (SWIPE'), 0.843 (RAPT)
    CHECK(double(gross) / both < 0.02);  // measured 0
    CHECK(mean_error < 0.035);           // measured 0.011 (SWIPE'), 0.024 (RAPT)
  }
}
