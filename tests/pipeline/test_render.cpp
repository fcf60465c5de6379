// The lip renderer: the sensors of every built-in layout are found, and a
// drawn frame's lip opening in pixels follows the MH that drew it (measured
// on the pixels, no stored image).
#include "avmap/pipeline/render.hpp"

#include "avmap/features/visual.hpp"
#include "avmap/kernels/error.hpp"

#include <catch2/catch.hpp>

#include <cmath>

using namespace avmap;
using namespace avmap::pipeline;

namespace {

// Vertical extent (rows) of the pixels of colour c in a band of columns left of
// the front view's centre (the lips' arcs cross it; a jaw sensor is drawn at the centre).
double opening_in_pixels(const LipRenderer& r, const std::vector<std::uint8_t>& rgb, Rgb c) {
  int top = -1, bottom = -1;
  for (int y = r.top(); y < r.views_bottom(); ++y)
    for (int x = r.split() * 36 / 100; x < r.split() * 42 / 100; ++x) {
      const std::uint8_t* p = &rgb[(std::size_t(y) * std::size_t(r.width()) + std::size_t(x)) * 3];
      if (std::abs(p[0] - c.r) < 20 && std::abs(p[1] - c.g) < 20 && std::abs(p[2] - c.b) < 20) {
        if (top < 0) top = y;
        bottom = y;
      }
    }
  return top < 0 ? 0.0 : double(bottom - top);
}

double correlation(const std::vector<double>& a, const std::vector<double>& b) {
  const double n = double(a.size());
  double ma = 0, mb = 0;
  for (std::size_t i = 0; i < a.size(); ++i) ma += a[i] / n, mb += b[i] / n;
  double sab = 0, saa = 0, sbb = 0;
  for (std::size_t i = 0; i < a.size(); ++i) sab += (a[i] - ma) * (b[i] - mb), saa += (a[i] - ma) * (a[i] - ma), sbb += (b[i] - mb) * (b[i] - mb);
  return sab / std::sqrt(saa * sbb);
}

}  // namespace

TEST_CASE("lip_geometry finds the lip sensors and axes of every built-in layout", "[render]") {
  const LipGeometry stem = lip_geometry(builtin_layout("stem-e2va"), "test");
  // UL, LL, LC, RC × x, y, z: MH on z (vertical), MW on y (lateral), depth x.
  CHECK(stem.upper == LipGeometry::Sensor{1, 2, 0});
  CHECK(stem.lower == LipGeometry::Sensor{4, 5, 3});
  CHECK(stem.left == LipGeometry::Sensor{7, 8, 6});
  CHECK(stem.right == LipGeometry::Sensor{10, 11, 9});
  CHECK(stem.jaw == LipGeometry::Sensor{-1, -1, -1});
  const LipGeometry mocha = lip_geometry(builtin_layout("mocha"), "test");  // UL, LL, LI, UI × x, y: no lateral axis
  CHECK(mocha.upper == LipGeometry::Sensor{-1, 1, 0});
  CHECK(mocha.jaw == LipGeometry::Sensor{-1, 5, 4});
  CHECK_FALSE(mocha.has(mocha.left, LipGeometry::vertical));
  const LipGeometry mview = lip_geometry(builtin_layout("mview"), "test");  // one corner (ML), a jaw
  CHECK(mview.left[LipGeometry::vertical] >= 0);
  CHECK(mview.jaw[LipGeometry::vertical] >= 0);
  CHECK(lip_geometry(builtin_layout("xrmb"), "test").jaw == LipGeometry::Sensor{-1, 5, 4});
  VisualLayout no_lips{{"TT_x", "TT_y"}, {}};
  CHECK_THROWS_WITH(lip_geometry(no_lips, "m.npz"), Catch::Contains("m.npz") && Catch::Contains("nothing to draw"));
}

TEST_CASE("a drawn frame's lip opening follows MH, and the measured track is drawn beside the prediction", "[render]") {
  for (const char* format : {"stem-e2va", "mocha"}) {
    CAPTURE(format);
    const VisualLayout layout = builtin_layout(format);
    const LipGeometry g = lip_geometry(layout, "test");
    const Eigen::Index frames = 40;
    // A neutral mouth, the upper lip moving with a sine and the lower with another.
    RowMatrix positions = RowMatrix::Zero(frames, Eigen::Index(layout.channels.size()));
    RowMatrix measured = positions;
    for (Eigen::Index t = 0; t < frames; ++t) {
      const double s = std::sin(0.3 * double(t)), c = std::cos(0.17 * double(t));
      for (RowMatrix* m : {&positions, &measured}) {
        const double shift = m == &measured ? 2.5 : 0.0;  // the measurement a little wider open, so that both are seen
        (*m)(t, g.upper[LipGeometry::vertical]) = 12.0 + 4.0 * s + shift;
        (*m)(t, g.lower[LipGeometry::vertical]) = -12.0 - 3.0 * c - shift;
        for (const auto* sensor : {&g.left, &g.right, &g.jaw})
          if ((*sensor)[LipGeometry::vertical] >= 0) (*m)(t, (*sensor)[LipGeometry::vertical]) = sensor == &g.jaw ? -30.0 : 0.0;
        if (g.has(g.left, LipGeometry::lateral)) (*m)(t, g.left[LipGeometry::lateral]) = 28.0;
        if (g.has(g.right, LipGeometry::lateral)) (*m)(t, g.right[LipGeometry::lateral]) = -28.0;
      }
    }
    const auto definitions = articulator_definitions(layout);
    RenderScene scene;
    scene.layout = layout;
    scene.caption = "test";
    scene.tracks.push_back({"predicted", positions, features::articulators(positions, definitions), track_colour(0), 4});
    scene.tracks.push_back({"measured", measured, features::articulators(measured, definitions), track_colour(1), 2});
    const LipRenderer r(scene, 640, 480, "test");
    REQUIRE(r.frames() == frames);
    std::vector<double> pixels, mh, measured_pixels, measured_mh;
    std::vector<std::uint8_t> rgb;
    for (Eigen::Index t = 0; t < frames; ++t) {
      r.draw(t, rgb);
      REQUIRE(rgb.size() == std::size_t(640 * 480 * 3));
      pixels.push_back(opening_in_pixels(r, rgb, track_colour(0)));
      measured_pixels.push_back(opening_in_pixels(r, rgb, track_colour(1)));
      mh.push_back(scene.tracks[0].articulators(t, 0));
      measured_mh.push_back(scene.tracks[1].articulators(t, 0));
    }
    CHECK(correlation(pixels, mh) > 0.99);
    CHECK(correlation(measured_pixels, measured_mh) > 0.99);
    CHECK(*std::max_element(pixels.begin(), pixels.end()) > 40.0);
    // The text layer names every track.
    const std::string text = r.text_filters("/font.ttf");
    CHECK(text.find("text='predicted'") != std::string::npos);
    CHECK(text.find("text='measured'") != std::string::npos);
  }
}

TEST_CASE("the renderer refuses tracks that do not fit the layout or each other", "[render]") {
  const VisualLayout layout = builtin_layout("stem-e2va");
  RenderScene scene;
  scene.layout = layout;
  scene.tracks.push_back({"predicted", RowMatrix::Zero(10, 12), RowMatrix::Zero(10, 2), track_colour(0), 3});
  scene.tracks.push_back({"measured", RowMatrix::Zero(9, 12), RowMatrix::Zero(9, 2), track_colour(1), 3});
  CHECK_THROWS_WITH(LipRenderer(scene, 640, 480, "m.npz"), Catch::Contains("measured has 9 frames"));
  scene.tracks.pop_back();
  scene.tracks.front().positions = RowMatrix::Zero(10, 11);
  CHECK_THROWS_WITH(LipRenderer(scene, 640, 480, "m.npz"), Catch::Contains("11 channels"));
  scene.tracks.front().positions = RowMatrix::Constant(10, 12, std::nan(""));
  CHECK_THROWS_WITH(LipRenderer(scene, 640, 480, "m.npz"), Catch::Contains("not finite"));
  // Wild but finite values (a diverged prediction) draw without overflowing anything.
  scene.tracks.front().positions = RowMatrix::Zero(10, 12);
  scene.tracks.front().positions(4, 2) = 1e300;
  scene.tracks.front().positions(5, 5) = -1e12;
  scene.tracks.front().articulators = RowMatrix::Constant(10, 2, 1e200);
  const LipRenderer wild(scene, 640, 480, "m.npz");
  std::vector<std::uint8_t> rgb;
  for (Eigen::Index t = 0; t < 10; ++t) CHECK_NOTHROW(wild.draw(t, rgb));
}
