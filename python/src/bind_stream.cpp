// Streaming synthesis from Python (pipeline/stream.hpp), for avmap.serve:
// samples pushed as they arrive, the frames decided so far taken as arrays,
// with the lip points `avmap render` draws (render.hpp) for each frame.
#include "convert.hpp"

#include "avmap/pipeline/render.hpp"
#include "avmap/pipeline/stream.hpp"

#include <pybind11/stl.h>

#include <cmath>
#include <limits>
#include <memory>

namespace avmap::python {
namespace {

// Frames × 15: upper, lower, left, right, jaw (NaN where the layout has none), each (lateral, vertical, depth) in mm.
RowMatrix lip_rows(const pipeline::LipGeometry& geometry, const RowMatrix& positions) {
  RowMatrix out(positions.rows(), 15);
  const pipeline::LipPoints::Point nan{std::nan(""), std::nan(""), std::nan("")};
  for (Eigen::Index t = 0; t < positions.rows(); ++t) {
    const pipeline::LipPoints l = pipeline::lip_points(geometry, positions, t);
    const pipeline::LipPoints::Point* points[] = {&l.upper, &l.lower, &l.left, &l.right, l.jaw ? &*l.jaw : &nan};
    for (int k = 0; k < 5; ++k)
      for (int a = 0; a < 3; ++a) out(t, 3 * k + a) = (*points[k])[std::size_t(a)];
  }
  return out;
}

// One stream and what it draws with. Not thread-safe: one caller at a time (the GIL is released while it runs).
class PyAudioStream {
 public:
  PyAudioStream(const pipeline::AvModel& model, double input_rate, int lag, int pitch_lookahead)
      : model_(model), geometry_(pipeline::lip_geometry(model.layout, "stream")) {
    pipeline::StreamOptions o;
    o.lag = lag;
    o.pitch_lookahead = pitch_lookahead;
    stream_ = std::make_unique<pipeline::AudioStream>(model, input_rate, o);
  }

  void push(const py::array_t<double, py::array::forcecast>& samples) {
    if (samples.ndim() != 1) throw py::value_error("samples must be 1-dimensional (mono, full scale ±1)");
    const std::span<const double> s(samples.data(), std::size_t(samples.size()));
    py::gil_scoped_release release;
    stream_->push(s);
  }

  void finish() {
    py::gil_scoped_release release;
    stream_->finish();
  }

  py::dict take() {
    const Eigen::Index first = stream_->frames_taken();
    pipeline::AvModel::Prediction p;
    RowMatrix lips;
    {
      py::gil_scoped_release release;
      p = stream_->take();
      lips = lip_rows(geometry_, p.positions);
    }
    py::dict d;
    d["first"] = first;
    d["articulators"] = to_array(std::move(p.articulators));
    d["positions"] = to_array(std::move(p.positions));
    d["lips"] = to_array(std::move(lips));
    return d;
  }

  py::dict describe() const {
    const pipeline::StreamLatency l = stream_->latency();
    py::dict d;
    d["frame_rate"] = l.frame_rate;
    d["latency_ms"] = 1000.0 * l.seconds();
    d["lag_frames"] = l.lag_frames;
    d["pitch_lookahead_frames"] = l.pitch_frames;
    d["context_frames"] = l.context_frames;
    d["window_ms"] = 1000.0 * l.window_seconds;
    d["articulators"] = pipeline::articulator_names(model_.layout);
    d["method"] = std::string(hmm::to_string(model_.mapper.method));
    d["measured_corners"] = geometry_.has(geometry_.left, pipeline::LipGeometry::vertical) ||
                            geometry_.has(geometry_.right, pipeline::LipGeometry::vertical);
    d["measured_width"] = geometry_.has(geometry_.upper, pipeline::LipGeometry::lateral);
    d["has_jaw"] = geometry_.has(geometry_.jaw, pipeline::LipGeometry::vertical);
    return d;
  }

  Eigen::Index frames_taken() const noexcept { return stream_->frames_taken(); }

 private:
  const pipeline::AvModel& model_;
  pipeline::LipGeometry geometry_;
  std::unique_ptr<pipeline::AudioStream> stream_;
};

}  // namespace

void bind_stream(py::module_& module) {
  py::class_<PyAudioStream>(module, "AudioStream")
      .def(py::init<const pipeline::AvModel&, double, int, int>(), py::arg("model"), py::arg("input_rate"), py::arg("lag"),
           py::arg("pitch_lookahead"), py::keep_alive<1, 2>())
      .def("push", &PyAudioStream::push, py::arg("samples"))
      .def("finish", &PyAudioStream::finish)
      .def("take", &PyAudioStream::take)
      .def("describe", &PyAudioStream::describe)
      .def_property_readonly("frames_taken", &PyAudioStream::frames_taken);
  // The lip points of marker positions (frames × channels of the model's layout), as take() gives them.
  module.def(
      "lip_points",
      [](const pipeline::AvModel& model, const Array& positions) {
        if (positions.ndim() != 2 || positions.shape(1) != py::ssize_t(model.layout.channels.size()))
          throw py::value_error("positions must be frames × the model's channels");
        return to_array(lip_rows(pipeline::lip_geometry(model.layout, "lip_points"), to_matrix(positions, "positions")));
      },
      py::arg("model"), py::arg("positions"));
}

}  // namespace avmap::python
