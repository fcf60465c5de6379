#include "avmap/io/audio.hpp"

#include "avmap/io/files.hpp"
#include "avmap/kernels/error.hpp"
#include "test_support.hpp"

#include <sndfile.h>

#include <Eigen/Dense>
#include <catch2/catch.hpp>

#include <cmath>
#include <numbers>

using namespace avmap;

namespace {
// Least-squares fit of A sin(2πft) + B cos(2πft) + C; returns amplitude and residual RMS.
std::pair<double, double> fit_sine(const std::vector<double>& x, double rate, double f, std::size_t skip) {
  const Eigen::Index n = Eigen::Index(x.size() - 2 * skip);
  Eigen::MatrixXd basis(n, 3);
  Eigen::VectorXd y(n);
  for (Eigen::Index i = 0; i < n; ++i) {
    const double t = double(i + Eigen::Index(skip)) / rate;
    basis(i, 0) = std::sin(2 * std::numbers::pi * f * t);
    basis(i, 1) = std::cos(2 * std::numbers::pi * f * t);
    basis(i, 2) = 1.0;
    y(i) = x[std::size_t(i) + skip];
  }
  const Eigen::Vector3d c = basis.colPivHouseholderQr().solve(y);
  return {std::hypot(c(0), c(1)), std::sqrt((basis * c - y).squaredNorm() / double(n))};
}
}  // namespace

TEST_CASE("resampling preserves a sine's frequency and amplitude", "[io][audio]") {
  const double from = 48000.0, f = 440.0, amplitude = 0.5;
  std::vector<double> x(48000);
  for (std::size_t i = 0; i < x.size(); ++i) x[i] = amplitude * std::sin(2 * std::numbers::pi * f * double(i) / from);
  for (double to : {16000.0, 22050.0, 44100.0}) {
    INFO("to " << to << " Hz");
    const std::vector<double> y = io::resample(x, from, to);
    CHECK(y.size() == std::size_t(std::llround(to)));
    const auto [a, residual] = fit_sine(y, to, f, std::size_t(to / 20));
    CHECK(a == Approx(amplitude).epsilon(1e-3));
    CHECK(residual < 1e-3);
  }
}

TEST_CASE("audio files are read through libsndfile, mixed to mono, and bad files get clear errors", "[io][audio]") {
  const auto dir = test::temp_dir("audio");
  const auto path = (dir / "stereo.wav").string();
  SF_INFO info{};
  info.samplerate = 8000;
  info.channels = 2;
  info.format = SF_FORMAT_WAV | SF_FORMAT_PCM_16;
  SNDFILE* file = sf_open(path.c_str(), SFM_WRITE, &info);
  REQUIRE(file != nullptr);
  std::vector<double> frames = {0.5, -0.25, 0.25, 0.25, 0.0, 1.0};
  sf_writef_double(file, frames.data(), 3);
  sf_close(file);
  const io::Audio a = io::read_audio(path);
  CHECK(a.sample_rate == 8000.0);
  REQUIRE(a.samples.size() == 3);
  CHECK(a.samples[0] == Approx(0.125).margin(1e-4));
  CHECK(a.samples[1] == Approx(0.25).margin(1e-4));
  CHECK(io::read_audio(path, 16000.0).samples.size() == 6);
  CHECK_THROWS_WITH(io::read_audio(dir / "absent.wav"), Catch::Contains("absent.wav: no such file"));
  io::write_file_atomically(dir / "text.wav", "this is not audio");
  CHECK_THROWS_WITH(io::read_audio(dir / "text.wav"), Catch::Contains("text.wav: not a readable audio file"));
  const std::string full = io::read_file(path);
  io::write_file_atomically(dir / "truncated.wav", full.substr(0, 30));
  CHECK_THROWS_WITH(io::read_audio(dir / "truncated.wav"), Catch::Contains("truncated.wav: "));
}
