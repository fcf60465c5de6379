// Visual layouts: the built-in ones of each motion format, their checks and
// the articulators they define (corpus.hpp).
#include "avmap/pipeline/corpus.hpp"

#include "avmap/kernels/error.hpp"

#include <fmt/format.h>
#include <fmt/ranges.h>

#include <algorithm>
#include <set>

namespace avmap::pipeline {
namespace {

std::vector<std::string> sensor_axes(std::initializer_list<const char*> sensors, std::initializer_list<const char*> axes) {
  std::vector<std::string> names;
  for (const char* s : sensors)
    for (const char* a : axes) names.push_back(std::string(s) + "_" + a);
  return names;
}

}  // namespace

VisualLayout builtin_layout(std::string_view format) {
  VisualLayout l;
  if (format == "stem-e2va") {
    l.channels = sensor_axes({"UL", "LL", "LC", "RC"}, {"x", "y", "z"});
    l.articulators = {{"MH", "UL_z", "LL_z"}, {"MW", "LC_y", "RC_y"}};
  } else if (format == "mocha") {
    l.channels = sensor_axes({"UL", "LL", "LI", "UI"}, {"x", "y"});
    l.articulators = {{"MH", "UL_y", "LL_y"}, {"CH", "UI_y", "LI_y"}};
  } else if (format == "xrmb") {
    l.channels = sensor_axes({"UL", "LL", "MNI"}, {"x", "y"});
    l.articulators = {{"MH", "UL_y", "LL_y"}};
  } else if (format == "mview") {
    l.channels = sensor_axes({"UL", "LL", "ML", "JAW"}, {"x", "y", "z"});
    l.articulators = {{"MH", "UL_z", "LL_z"}, {"CH", "UL_z", "JAW_z"}};
  } else {
    fail("no built-in visual layout for motion format '{}' (a manifest gives one in \"layout\")", format);
  }
  return l;
}

void validate(const VisualLayout& l, std::string_view where) {
  if (l.channels.empty()) fail("{}: the visual layout has no channels", where);
  std::set<std::string> channels, names;
  for (const auto& c : l.channels) {
    if (c.empty()) fail("{}: the visual layout has an empty channel name", where);
    if (!channels.insert(c).second) fail("{}: the visual layout repeats channel '{}'", where, c);
  }
  for (const auto& a : l.articulators) {
    if (a.name.empty()) fail("{}: a layout articulator has no name", where);
    if (!names.insert(a.name).second) fail("{}: the visual layout repeats articulator '{}'", where, a.name);
    for (const auto& c : {a.plus, a.minus})
      if (!channels.count(c))
        fail("{}: articulator {} uses channel '{}', which is not in the visual vector ({}): truth and prediction could not "
             "measure it the same way",
             where, a.name, c, fmt::join(l.channels, ", "));
  }
}

std::vector<features::ArticulatorDefinition> articulator_definitions(const VisualLayout& l) {
  auto column = [&](const std::string& name) {
    return Eigen::Index(std::find(l.channels.begin(), l.channels.end(), name) - l.channels.begin());
  };
  std::vector<features::ArticulatorDefinition> out;
  for (const auto& a : l.articulators) out.push_back({a.name, column(a.plus), column(a.minus)});
  return out;
}

std::vector<std::string> articulator_names(const VisualLayout& l) {
  std::vector<std::string> out;
  for (const auto& a : l.articulators) out.push_back(a.name);
  return out;
}

const std::vector<std::string>& motion_formats() {
  static const std::vector<std::string> formats = {"stem-e2va", "mview", "mocha", "xrmb", "csv"};
  return formats;
}

}  // namespace avmap::pipeline
