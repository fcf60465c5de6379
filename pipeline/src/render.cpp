#include "avmap/pipeline/render.hpp"

#include "avmap/kernels/error.hpp"

#include <fmt/format.h>

#include <algorithm>
#include <cmath>
#include <limits>
#include <map>
#include <optional>

namespace avmap::pipeline {
namespace {

constexpr Rgb kBackground{28, 29, 34}, kPanel{36, 38, 44}, kGrid{70, 72, 80}, kCursor{235, 235, 235};
constexpr double kNominalHalfWidth = 25.0;  // mm: half the mouth width drawn where the layout has no corners

// An RGB image with anti-aliased thick segments and discs.
class Canvas {
 public:
  Canvas(int width, int height, std::vector<std::uint8_t>& rgb) : w_(width), h_(height), px_(rgb) {
    px_.resize(std::size_t(w_) * std::size_t(h_) * 3);
  }

  void fill(int x0, int y0, int x1, int y1, Rgb c) {
    x0 = std::max(x0, 0), y0 = std::max(y0, 0), x1 = std::min(x1, w_), y1 = std::min(y1, h_);
    for (int y = y0; y < y1; ++y)
      for (int x = x0; x < x1; ++x) put(x, y, c, 1.0);
  }

  // A segment of the given width with round ends, clipped to [cx0, cx1) × [cy0, cy1).
  void segment(double ax, double ay, double bx, double by, double width, Rgb c, int cx0, int cy0, int cx1, int cy1) {
    if (!(std::isfinite(ax) && std::isfinite(ay) && std::isfinite(bx) && std::isfinite(by))) return;
    const double r = 0.5 * width;
    // The bounding box clipped in floating point first: a point far off the canvas (a wild prediction)
    // must not overflow the conversion to int.
    const auto clip = [](double v, int lo, int hi) { return int(std::clamp(v, double(lo), double(hi))); };
    const int x0 = clip(std::floor(std::min(ax, bx) - r - 1), cx0, cx1), x1 = clip(std::ceil(std::max(ax, bx) + r + 1), cx0, cx1);
    const int y0 = clip(std::floor(std::min(ay, by) - r - 1), cy0, cy1), y1 = clip(std::ceil(std::max(ay, by) + r + 1), cy0, cy1);
    const double dx = bx - ax, dy = by - ay, length2 = dx * dx + dy * dy;
    for (int y = y0; y < y1; ++y)
      for (int x = x0; x < x1; ++x) {
        const double px = x + 0.5 - ax, py = y + 0.5 - ay;
        const double s = length2 > 0 ? std::clamp((px * dx + py * dy) / length2, 0.0, 1.0) : 0.0;
        const double ex = px - s * dx, ey = py - s * dy;
        const double coverage = std::clamp(r + 0.5 - std::sqrt(ex * ex + ey * ey), 0.0, 1.0);
        if (coverage > 0) put(x, y, c, coverage);
      }
  }

 private:
  void put(int x, int y, Rgb c, double a) {
    std::uint8_t* p = &px_[(std::size_t(y) * std::size_t(w_) + std::size_t(x)) * 3];
    p[0] = std::uint8_t(std::lround(p[0] + a * (c.r - p[0])));
    p[1] = std::uint8_t(std::lround(p[1] + a * (c.g - p[1])));
    p[2] = std::uint8_t(std::lround(p[2] + a * (c.b - p[2])));
  }

  int w_, h_;
  std::vector<std::uint8_t>& px_;
};

// Sensor name → (axis suffix → column) of the visual vector.
std::map<std::string, std::map<std::string, Eigen::Index>> sensors_of(const VisualLayout& layout) {
  std::map<std::string, std::map<std::string, Eigen::Index>> out;
  for (std::size_t c = 0; c < layout.channels.size(); ++c) {
    const std::string& name = layout.channels[c];
    const auto at = name.rfind('_');
    if (at == std::string::npos || at == 0 || at + 1 == name.size()) continue;
    out[name.substr(0, at)][name.substr(at + 1)] = Eigen::Index(c);
  }
  return out;
}

std::string axis_of(const std::string& channel) {
  const auto at = channel.rfind('_');
  return at == std::string::npos ? std::string() : channel.substr(at + 1);
}

LipPoints::Point sensor_point(const LipGeometry::Sensor& s, const RowMatrix& positions, Eigen::Index t) {
  LipPoints::Point p{};
  for (std::size_t k = 0; k < 3; ++k) p[k] = s[k] >= 0 ? positions(t, s[k]) : 0.0;
  return p;
}

}  // namespace

LipPoints lip_points(const LipGeometry& g, const RowMatrix& positions, Eigen::Index t) {
  LipPoints l;
  l.upper = sensor_point(g.upper, positions, t);
  l.lower = sensor_point(g.lower, positions, t);
  const bool left = g.has(g.left, LipGeometry::vertical), right = g.has(g.right, LipGeometry::vertical);
  l.measured_width = g.has(g.upper, LipGeometry::lateral);
  l.measured_corners = left || right;
  const double mid_lateral = 0.5 * (l.upper[0] + l.lower[0]);
  if (left) l.left = sensor_point(g.left, positions, t);
  if (right) l.right = sensor_point(g.right, positions, t);
  if (left && !right) {
    l.right = l.left;
    l.right[0] = 2 * mid_lateral - l.left[0];
  } else if (right && !left) {
    l.left = l.right;
    l.left[0] = 2 * mid_lateral - l.right[0];
  } else if (!left && !right) {
    for (LipPoints::Point* c : {&l.left, &l.right}) {
      (*c)[1] = 0.5 * (l.upper[1] + l.lower[1]);
      (*c)[2] = 0.5 * (l.upper[2] + l.lower[2]) - 8.0;  // a little behind the lips
    }
    l.left[0] = mid_lateral + kNominalHalfWidth;
    l.right[0] = mid_lateral - kNominalHalfWidth;
  }
  if (!l.measured_width) {  // no lateral axis: corners at the nominal width
    l.left[0] = mid_lateral + kNominalHalfWidth;
    l.right[0] = mid_lateral - kNominalHalfWidth;
  }
  if (g.has(g.jaw, LipGeometry::vertical)) l.jaw = sensor_point(g.jaw, positions, t);
  return l;
}

namespace {

// The quadratic Bézier from a to b through m at its middle, as a polyline.
std::vector<std::array<double, 2>> arc_through(std::array<double, 2> a, std::array<double, 2> m, std::array<double, 2> b) {
  const std::array<double, 2> control = {2 * m[0] - 0.5 * (a[0] + b[0]), 2 * m[1] - 0.5 * (a[1] + b[1])};
  std::vector<std::array<double, 2>> out;
  constexpr int kSteps = 24;
  for (int i = 0; i <= kSteps; ++i) {
    const double s = double(i) / kSteps, u = 1 - s;
    out.push_back({u * u * a[0] + 2 * u * s * control[0] + s * s * b[0], u * u * a[1] + 2 * u * s * control[1] + s * s * b[1]});
  }
  return out;
}

// Only characters that need no escaping in an ffmpeg filter graph.
std::string drawtext_safe(std::string_view text) {
  std::string out;
  for (unsigned char ch : text)
    out += (std::isalnum(ch) || std::string_view(" _.,()+-=/#").find(char(ch)) != std::string_view::npos) ? char(ch) : '_';
  return out;
}

std::string drawtext(const std::string& font, std::string_view text, int x, int y, int size, Rgb c) {
  return fmt::format("drawtext=fontfile='{}':expansion=none:text='{}':x={}:y={}:fontsize={}:fontcolor=0x{:02x}{:02x}{:02x}", font,
                     drawtext_safe(text), x, y, size, c.r, c.g, c.b);
}

}  // namespace

LipGeometry lip_geometry(const VisualLayout& layout, std::string_view where) {
  const auto sensors = sensors_of(layout);
  const auto find_articulator = [&](std::string_view name) -> const VisualLayout::Articulator* {
    for (const auto& a : layout.articulators)
      if (a.name == name) return &a;
    return nullptr;
  };
  const auto* mh = find_articulator("MH");
  if (!sensors.count("UL") || !sensors.count("LL") || !mh)
    fail("{}: the visual layout has no upper and lower lip (UL_*, LL_* channels and an MH articulator): nothing to draw (channels: {})",
         where, fmt::join(layout.channels, ", "));
  const std::string vertical = axis_of(mh->plus);
  std::string lateral;
  if (const auto* mw = find_articulator("MW")) lateral = axis_of(mw->plus);
  std::vector<std::string> free;
  for (const auto& [axis, column] : sensors.at("UL"))
    if (axis != vertical && axis != lateral) free.push_back(axis);
  std::string depth;
  if (std::find(free.begin(), free.end(), "x") != free.end()) depth = "x";
  else if (!free.empty()) depth = free.front();
  std::erase(free, depth);
  if (lateral.empty() && !free.empty()) lateral = free.front();
  const std::array<std::string, 3> axes = {lateral, vertical, depth};
  const auto sensor = [&](std::initializer_list<const char*> names) {
    LipGeometry::Sensor s{-1, -1, -1};
    for (const char* n : names) {
      const auto it = sensors.find(n);
      if (it == sensors.end()) continue;
      for (std::size_t k = 0; k < 3; ++k)
        if (!axes[k].empty() && it->second.count(axes[k])) s[k] = it->second.at(axes[k]);
      return s;
    }
    return s;
  };
  LipGeometry g;
  g.upper = sensor({"UL"});
  g.lower = sensor({"LL"});
  g.left = sensor({"LC", "ML"});
  g.right = sensor({"RC"});
  g.jaw = sensor({"JAW", "LI", "MNI"});
  if (!g.has(g.upper, LipGeometry::vertical) || !g.has(g.lower, LipGeometry::vertical))
    fail("{}: the visual layout has no {} coordinate of both UL and LL (MH's axis)", where, vertical);
  return g;
}

Rgb track_colour(std::size_t index) {
  static const Rgb colours[] = {{236, 64, 52}, {70, 205, 100}, {80, 150, 245}, {235, 195, 45}, {205, 90, 215}, {60, 210, 215}};
  return colours[index % (sizeof colours / sizeof colours[0])];
}

LipRenderer::LipRenderer(RenderScene scene, int width, int height, std::string_view where)
    : scene_(std::move(scene)), lips_(lip_geometry(scene_.layout, where)), width_(width), height_(height) {
  if (width < 160 || height < 160 || width > 8192 || height > 8192) fail("{}: frame size {}×{} out of range", where, width, height);
  if (scene_.tracks.empty()) fail("{}: nothing to draw", where);
  if (!(scene_.frame_rate > 0.0 && scene_.frame_rate <= 1000.0)) fail("{}: frame rate {} out of range", where, scene_.frame_rate);
  if (!(scene_.trace_seconds > 0.0 && scene_.trace_seconds <= 3600.0)) fail("{}: trace window {} s out of range", where, scene_.trace_seconds);
  frames_ = scene_.tracks.front().positions.rows();
  const auto channels = Eigen::Index(scene_.layout.channels.size()), articulators = Eigen::Index(scene_.layout.articulators.size());
  for (const auto& t : scene_.tracks) {
    if (t.positions.cols() != channels || t.articulators.cols() != articulators)
      fail("{}: {} has {} channels and {} articulators, the layout {} and {}", where, t.label, t.positions.cols(), t.articulators.cols(),
           channels, articulators);
    if (t.positions.rows() != frames_ || t.articulators.rows() != frames_)
      fail("{}: {} has {} frames, {} has {}", where, t.label, t.positions.rows(), scene_.tracks.front().label, frames_);
    if (!t.positions.allFinite() || !t.articulators.allFinite()) fail("{}: {} has values that are not finite", where, t.label);
  }
  if (frames_ < 1) fail("{}: no frames to draw", where);
  top_ = std::max(32, height_ / 18);
  views_bottom_ = top_ + (height_ - top_) * 3 / 5;
  views_ = {View{0, top_, split(), views_bottom_, LipGeometry::lateral, LipGeometry::vertical, 0, 0, 1},
            View{split(), top_, width_, views_bottom_, LipGeometry::depth, LipGeometry::vertical, 0, 0, 1}};
  for (View& v : views_) fit_view(v);
  for (Eigen::Index k = 0; k < articulators; ++k) {
    double lo = std::numeric_limits<double>::infinity(), hi = -lo;
    for (const auto& t : scene_.tracks) lo = std::min(lo, t.articulators.col(k).minCoeff()), hi = std::max(hi, t.articulators.col(k).maxCoeff());
    const double pad = std::max(0.1 * (hi - lo), 0.5);
    trace_ranges_.emplace_back(lo - pad, hi + pad);
  }
}

void LipRenderer::fit_view(View& v) const {
  double lo[2] = {std::numeric_limits<double>::infinity(), std::numeric_limits<double>::infinity()}, hi[2] = {-lo[0], -lo[1]};
  for (const auto& track : scene_.tracks)
    for (Eigen::Index t = 0; t < frames_; ++t) {
      const LipPoints l = lip_points(lips_, track.positions, t);
      std::vector<LipPoints::Point> points = {l.upper, l.lower, l.left, l.right};
      if (l.jaw) points.push_back(*l.jaw);
      for (const auto& p : points) {
        const double q[2] = {p[std::size_t(v.horizontal)], p[std::size_t(v.vertical)]};
        for (int k = 0; k < 2; ++k) lo[k] = std::min(lo[k], q[k]), hi[k] = std::max(hi[k], q[k]);
      }
    }
  v.centre_h = 0.5 * (lo[0] + hi[0]);
  v.centre_v = 0.5 * (lo[1] + hi[1]);
  const double range_h = std::max(hi[0] - lo[0], 10.0), range_v = std::max(hi[1] - lo[1], 10.0);
  v.scale = 0.8 * std::min((v.x1 - v.x0) / range_h, (v.y1 - v.y0 - 40) / range_v);
}

void LipRenderer::draw(Eigen::Index t, std::vector<std::uint8_t>& rgb) const {
  if (t < 0 || t >= frames_) fail("render: frame {} of {}", t, frames_);
  Canvas canvas(width_, height_, rgb);
  canvas.fill(0, 0, width_, height_, kBackground);
  for (const View& v : views_) canvas.fill(v.x0 + 4, v.y0 + 4, v.x1 - 4, v.y1 - 4, kPanel);

  // The views: every track's lips, the first track last (on top).
  for (std::size_t i = scene_.tracks.size(); i-- > 0;) {
    const RenderTrack& track = scene_.tracks[i];
    const LipPoints l = lip_points(lips_, track.positions, t);
    for (std::size_t k = 0; k < views_.size(); ++k) {
      const View& v = views_[k];
      const auto px = [&](const LipPoints::Point& p) -> std::array<double, 2> {
        return {0.5 * (v.x0 + v.x1) + v.scale * (p[std::size_t(v.horizontal)] - v.centre_h),
                0.5 * (v.y0 + v.y1 + 20) - v.scale * (p[std::size_t(v.vertical)] - v.centre_v)};
      };
      const auto stroke = [&](const std::vector<std::array<double, 2>>& line, double width) {
        for (std::size_t s = 1; s < line.size(); ++s)
          canvas.segment(line[s - 1][0], line[s - 1][1], line[s][0], line[s][1], width, track.colour, v.x0 + 4, v.y0 + 4, v.x1 - 4, v.y1 - 4);
      };
      const auto dot = [&](const LipPoints::Point& p, double diameter) { stroke({px(p), px(p)}, diameter); };
      if (k == 0) {  // front: upper lip corner → UL → corner, lower lip the same through LL
        stroke(arc_through(px(l.right), px(l.upper), px(l.left)), track.width);
        stroke(arc_through(px(l.right), px(l.lower), px(l.left)), track.width);
      } else {  // profile: each lip from its sensor back to the corners
        LipPoints::Point corner{};
        for (std::size_t a = 0; a < 3; ++a) corner[a] = 0.5 * (l.left[a] + l.right[a]);
        stroke({px(l.upper), px(corner), px(l.lower)}, track.width);
      }
      dot(l.upper, track.width + 5);
      dot(l.lower, track.width + 5);
      if (l.measured_corners) dot(l.left, track.width + 3), dot(l.right, track.width + 3);
      if (l.jaw) {
        stroke({px(l.lower), px(*l.jaw)}, 1.0);
        dot(*l.jaw, track.width + 3);
      }
    }
  }

  // Traces: a window of trace_seconds centred on the cursor, one strip per articulator.
  const auto articulators = Eigen::Index(scene_.layout.articulators.size());
  if (articulators == 0) return;
  const double seconds_per_px = scene_.trace_seconds / width_, first = double(t) / scene_.frame_rate - 0.5 * scene_.trace_seconds;
  const Eigen::Index f0 = std::max<Eigen::Index>(0, Eigen::Index(std::floor(first * scene_.frame_rate))),
                     f1 = std::min<Eigen::Index>(frames_ - 1, Eigen::Index(std::ceil((first + scene_.trace_seconds) * scene_.frame_rate)));
  for (Eigen::Index k = 0; k < articulators; ++k) {
    const auto [strip_top, strip_bottom] = strip_bounds(k);
    const int s0 = strip_top, s1 = strip_bottom;  // plain variables: lambdas capture them (structured bindings not in C++20 clang 14)
    canvas.fill(4, s0, width_ - 4, s1, kPanel);
    const auto [lo, hi] = trace_ranges_[std::size_t(k)];
    const auto y_of = [&, lo = lo, hi = hi](double value) { return s1 - 4 - (value - lo) / (hi - lo) * (s1 - s0 - 8); };
    canvas.segment(4, y_of(0.5 * (lo + hi)), width_ - 4, y_of(0.5 * (lo + hi)), 1.0, kGrid, 4, s0, width_ - 4, s1);
    for (std::size_t i = scene_.tracks.size(); i-- > 0;) {
      const RenderTrack& track = scene_.tracks[i];
      for (Eigen::Index f = f0 + 1; f <= f1; ++f) {
        const double xa = (double(f - 1) / scene_.frame_rate - first) / seconds_per_px, xb = (double(f) / scene_.frame_rate - first) / seconds_per_px;
        canvas.segment(xa, y_of(track.articulators(f - 1, k)), xb, y_of(track.articulators(f, k)), 2.0, track.colour, 4, s0, width_ - 4, s1);
      }
    }
    canvas.segment(0.5 * width_, s0, 0.5 * width_, s1, 1.5, kCursor, 4, s0, width_ - 4, s1);
  }
}

std::pair<int, int> LipRenderer::strip_bounds(Eigen::Index k) const {
  const int y0 = views_bottom_ + 4, strip = (height_ - 4 - y0) / int(scene_.layout.articulators.size());
  return {y0 + int(k) * strip + 2, y0 + int(k + 1) * strip - 2};
}

std::string LipRenderer::text_filters(const std::string& font) const {
  if (font.empty()) return {};
  const int big = std::max(14, height_ / 30), small = std::max(11, height_ / 45);
  std::vector<std::string> parts = {drawtext(font, scene_.caption, 12, (top_ - big) / 2, big, {235, 235, 235})};
  const bool width = lips_.has(lips_.upper, LipGeometry::lateral), corners = lips_.has(lips_.left, LipGeometry::vertical);
  parts.push_back(drawtext(font, width ? (corners ? "front" : "front (corners not measured)") : "front (width not measured)", 12,
                           top_ + 10, small, {170, 170, 175}));
  parts.push_back(drawtext(font, "profile", split() + 12, top_ + 10, small, {170, 170, 175}));
  for (std::size_t i = 0; i < scene_.tracks.size(); ++i)
    parts.push_back(drawtext(font, scene_.tracks[i].label, split() + 12, views_bottom_ - 12 - int(scene_.tracks.size() - i) * (small + 6),
                             small, scene_.tracks[i].colour));
  for (std::size_t k = 0; k < scene_.layout.articulators.size(); ++k) {
    const auto [lo, hi] = trace_ranges_[k];
    parts.push_back(drawtext(font, fmt::format("{} (mm, {:.0f} to {:.0f})", scene_.layout.articulators[k].name, lo, hi), 12,
                             strip_bounds(Eigen::Index(k)).first + 4, small, {200, 200, 205}));
  }
  return fmt::format("{}", fmt::join(parts, ","));
}

}  // namespace avmap::pipeline
