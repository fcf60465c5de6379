// Drawing the lips: frames of a lip-contour animation (front and profile
// views, articulator traces scrolling under a cursor) from marker
// trajectories in a corpus's visual layout, for `avmap render`.
#pragma once

#include "avmap/kernels/linalg.hpp"
#include "avmap/pipeline/corpus.hpp"

#include <array>
#include <cstdint>
#include <optional>
#include <string>
#include <string_view>
#include <utility>
#include <vector>

namespace avmap::pipeline {

// Where the lip sensors are in a layout's visual vector. Axes are found from
// the articulators: vertical = the axis of MH's channels, lateral = that of
// MW's (absent without MW), depth = the sensors' remaining axis (x where it
// is free). Sensors: UL, LL (required), corners LC, RC (or one, ML), jaw
// JAW, LI or MNI. A column is −1 where the layout lacks it.
struct LipGeometry {
  enum Axis { lateral = 0, vertical = 1, depth = 2 };
  using Sensor = std::array<Eigen::Index, 3>;  // columns by axis
  Sensor upper{-1, -1, -1}, lower{-1, -1, -1}, left{-1, -1, -1}, right{-1, -1, -1}, jaw{-1, -1, -1};
  bool has(const Sensor& s, Axis a) const noexcept { return s[std::size_t(a)] >= 0; }
};
// Throws naming `where` when the layout has no UL and LL with an MH articulator.
LipGeometry lip_geometry(const VisualLayout& layout, std::string_view where);

// The points `avmap render` draws for one frame, in the geometry's axes
// (lateral, vertical, depth; mm): the lips' sensors, and the corners
// measured or synthesised (mirrored from one corner, or at a nominal half
// width of 25 mm where the layout has none or no lateral axis). The front
// view draws each lip as the quadratic Bézier from corner to corner through
// its sensor; the profile view each lip from its sensor to the corners' middle.
struct LipPoints {
  using Point = std::array<double, 3>;
  Point upper{}, lower{}, left{}, right{};
  std::optional<Point> jaw;
  bool measured_corners = false, measured_width = false;
};
LipPoints lip_points(const LipGeometry& geometry, const RowMatrix& positions, Eigen::Index t);

struct Rgb {
  std::uint8_t r = 0, g = 0, b = 0;
};

// One trajectory to draw: marker positions (frames × layout channels) and
// articulators (frames × layout articulators).
struct RenderTrack {
  std::string label;  // "predicted (hmmi)", "measured", …
  RowMatrix positions, articulators;
  Rgb colour;
  int width = 3;  // line width in pixels
};

struct RenderScene {
  VisualLayout layout;
  double frame_rate = 60.0;
  std::string caption;              // sentence id and method
  std::vector<RenderTrack> tracks;  // drawn in reverse order: the first on top
  double trace_seconds = 3.0;       // width of the trace window
};

// The colours `avmap render` gives its tracks: the prediction, the
// measurement, then the overlays.
Rgb track_colour(std::size_t index);

class LipRenderer {
 public:
  // Throws naming `where` when the tracks are empty, differ in length or do
  // not match the layout.
  LipRenderer(RenderScene scene, int width, int height, std::string_view where);

  Eigen::Index frames() const noexcept { return frames_; }
  int width() const noexcept { return width_; }
  int height() const noexcept { return height_; }
  // Frame t as RGB bytes (height rows of width × 3).
  void draw(Eigen::Index t, std::vector<std::uint8_t>& rgb) const;
  // The ffmpeg drawtext chain that writes the caption, view names, trace
  // names and the legend (in the profile view, so that the front view holds
  // only the lips) onto every frame, in `font` (a TrueType file).
  std::string text_filters(const std::string& font) const;

  // Panels, in pixels: the front view [0, split) × [top, views_bottom), the
  // profile [split, width), the traces below (for tests and the legend).
  int top() const noexcept { return top_; }
  int views_bottom() const noexcept { return views_bottom_; }
  int split() const noexcept { return width_ / 2; }

 private:
  struct View {
    int x0, y0, x1, y1;          // panel
    int horizontal, vertical;    // LipGeometry axes shown
    double centre_h, centre_v, scale;  // mm → px
  };
  void fit_view(View& v) const;
  // Rows [first, second) of articulator k's trace strip.
  std::pair<int, int> strip_bounds(Eigen::Index k) const;

  RenderScene scene_;
  LipGeometry lips_;
  int width_, height_, top_, views_bottom_;
  Eigen::Index frames_ = 0;
  std::vector<View> views_;
  std::vector<std::pair<double, double>> trace_ranges_;  // per articulator
};

}  // namespace avmap::pipeline
