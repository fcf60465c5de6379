// The pipeline layer's bindings: the audio-visual bundle of `avmap train`,
// the front end (one feature set of a recording), WAV reading and corpora.
#include "convert.hpp"

#include "avmap/features/audio_features.hpp"
#include "avmap/io/audio.hpp"
#include "avmap/pipeline/adaptation.hpp"
#include "avmap/pipeline/av_model_file.hpp"
#include "avmap/pipeline/corpus.hpp"
#include "avmap/pipeline/dataset.hpp"
#include "avmap/pipeline/front_end.hpp"

#include <fmt/format.h>
#include <pybind11/stl.h>

#include <algorithm>
#include <string>

namespace avmap::python {

void bind_pipeline(py::module_& module) {
  // The audio-visual bundle of `avmap train`.
  auto prediction = [](const pipeline::AvModel& m, const pipeline::AvModel::Prediction& p) {
    py::dict d;
    d["components"] = to_array(p.components);
    d["positions"] = to_array(p.positions);
    d["articulators"] = to_array(p.articulators);
    d["channels"] = m.layout.channels;
    d["articulator_names"] = pipeline::articulator_names(m.layout);
    d["frame_rate"] = m.front_end.audio.framing.frame_rate;
    return d;
  };
  py::class_<pipeline::AvModel>(module, "AvModel")
      .def_readonly("features", &pipeline::AvModel::features)
      .def_readonly("context", &pipeline::AvModel::context)
      .def_readonly("motion_format", &pipeline::AvModel::motion_format)
      .def_readonly("corpus", &pipeline::AvModel::corpus)
      .def_readonly("trained_on", &pipeline::AvModel::trained_on)
      .def_property_readonly("method", [](const pipeline::AvModel& m) { return std::string(hmm::to_string(m.mapper.method)); })
      .def_property_readonly("front_end", [](const pipeline::AvModel& m) { return pipeline::to_json(m.front_end).dump(); })
      .def_property_readonly("channels", [](const pipeline::AvModel& m) { return m.layout.channels; })
      .def(
          "predict_wav",
          [prediction](const pipeline::AvModel& m, const std::string& path) {
            pipeline::AvModel::Prediction p;
            {
              py::gil_scoped_release release;
              p = m.predict(io::read_audio(path), path);
            }
            return prediction(m, p);
          },
          py::arg("path"))
      .def(
          "predict_audio",
          [prediction](const pipeline::AvModel& m, const py::array_t<double, py::array::forcecast>& samples, double rate) {
            if (samples.ndim() != 1) throw py::value_error("samples must be 1-dimensional (mono, full scale ±1)");
            io::Audio audio{std::vector<double>(samples.data(), samples.data() + samples.size()), rate};
            pipeline::AvModel::Prediction p;
            {
              py::gil_scoped_release release;
              p = m.predict(audio, "audio");
            }
            return prediction(m, p);
          },
          py::arg("samples"), py::arg("sample_rate"))
      // A copy adapted to the voice of these recordings (adaptation.hpp; their audio only).
      .def(
          "adapted",
          [](const pipeline::AvModel& m, const std::vector<std::string>& paths, const std::string& method, const std::string& form,
             double prior, double seconds, int iterations, double tolerance, int threads, const std::vector<double>& warps, int classes) {
            pipeline::AdaptationOptions o;
            if (warps.size() != 3) throw py::value_error("adapt: warps must be (low, high, step)");
            o.warp_low = warps[0], o.warp_high = warps[1], o.warp_step = warps[2];
            o.classes = classes;
            o.method = pipeline::parse_adaptation_method(method, "adapt: method", o.vtln);
            o.form = hmm::parse_transform_form(form, "adapt: form");
            o.prior_weight = prior;
            o.seconds = seconds;
            o.max_iterations = iterations;
            o.tolerance = tolerance;
            o.threads = threads;
            pipeline::validate(o, "adapt");
            if (paths.empty()) throw py::value_error("adapt: give at least one audio file");
            pipeline::AvModel out = m;
            {
              py::gil_scoped_release release;
              std::vector<pipeline::Recording> recordings;
              for (const auto& p : paths) recordings.push_back(pipeline::file_recording(p, p));
              const std::string what =
                  paths.size() == 1 ? paths.front() : fmt::format("{} … ({} audio files)", paths.front(), paths.size());
              out.adapt(pipeline::adapt_to_recordings(m, recordings, o, what));
            }
            return out;
          },
          py::arg("paths"), py::arg("method"), py::arg("form"), py::arg("prior"), py::arg("seconds"), py::arg("iterations"),
          py::arg("tolerance"), py::arg("threads"), py::arg("warps"), py::arg("classes"))
      .def_property_readonly("adaptation",
                             [](const pipeline::AvModel& m) -> py::object {
                               if (!m.adaptation) return py::none();
                               const pipeline::AudioAdaptation& a = *m.adaptation;
                               py::dict d;
                               d["method"] = pipeline::adaptation_name(a.vtln, a.method);
                               if (a.vtln) {
                                 d["warp"] = a.warp;
                                 d["warps"] = a.warps;
                                 d["warp_log_likelihoods"] = a.warp_log_likelihoods;
                               }
                               d["form"] = std::string(hmm::to_string(a.form));
                               d["prior"] = a.prior_weight;
                               d["source"] = a.source;
                               d["frames"] = a.frames;
                               d["iterations"] = a.iterations;
                               d["converged"] = a.converged;
                               d["decreases"] = a.decreases;
                               d["log_likelihood_before"] = a.log_likelihood_before;
                               d["log_likelihood_after"] = a.log_likelihood_after;
                               d["matrix"] = to_array(Eigen::MatrixXd(a.transform.matrix));
                               d["offset"] = to_array(Eigen::MatrixXd(a.transform.offset.transpose()));
                               if (a.adapts_means()) d["audio_means"] = to_array(a.audio_means);
                               if (a.mean_transform.size() > 0) d["mean_transform"] = to_array(a.mean_transform);
                               if (a.variance_transform.size() > 0) d["variance_transform"] = to_array(a.variance_transform);
                               if (!a.class_transforms.empty()) {
                                 d["classes"] = a.class_transforms.size();
                                 d["component_classes"] = a.component_classes;
                               }
                               return d;
                             })
      .def("save", [](const pipeline::AvModel& m, const std::string& path) { pipeline::save_av_model(path, m); }, py::arg("path"));
  module.def("load_av_model", [](const std::string& path) { return pipeline::load_av_model(path); }, py::arg("path"));

  // The front end: one feature set of a recording.
  module.def(
      "audio_features",
      [](const py::array_t<double, py::array::forcecast>& samples, double rate, const std::string& set, bool context,
         const std::string& front_end_json) {
        if (samples.ndim() != 1) throw py::value_error("samples must be 1-dimensional (mono, full scale ±1)");
        const pipeline::FrontEnd fe = front_end_json.empty() ? pipeline::FrontEnd{}
                                                             : pipeline::front_end_from_json(nlohmann::json::parse(front_end_json), "front_end");
        pipeline::validate(fe, "front_end");
        const features::FeatureSet which = features::parse_feature_set(set, "features");
        io::Audio audio{std::vector<double>(samples.data(), samples.data() + samples.size()), rate};
        RowMatrix x;
        {
          py::gil_scoped_release release;
          x = features::feature_matrix(pipeline::extract_audio_features(fe, audio, "audio"), which, context, fe.audio.context);
        }
        return to_array(std::move(x));
      },
      py::arg("samples"), py::arg("sample_rate"), py::arg("set"), py::arg("context"), py::arg("front_end") = "");
  module.def("default_front_end", [] { return pipeline::to_json(pipeline::FrontEnd{}).dump(); });
  module.def("read_wav", [](const std::string& path) {
    const io::Audio a = io::read_audio(path);
    return py::make_tuple(py::array_t<double>(py::ssize_t(a.samples.size()), a.samples.data()), a.sample_rate);
  });


  // Corpora: a manifest or a STEM-E2VA folder, read into arrays: as recorded (audio samples, motion at its own
  // rate), or frame-synchronous as the CLI trains on them (a feature set and the visual vectors at the front
  // end's frame rate, through the corpus policy and the feature cache).
  // A corpus's utterances, listed without reading a recording (avmap.serve's corpus sentences).
  module.def(
      "corpus_utterances",
      [](const std::string& manifest, const std::string& stem_e2va) {
        const pipeline::Corpus corpus = manifest.empty() ? pipeline::stem_e2va(stem_e2va) : pipeline::load_manifest(manifest);
        py::list out;
        for (const auto& u : corpus.utterances) {
          py::dict d;
          d["id"] = u.id;
          d["speaker"] = u.speaker;
          d["split"] = u.split;
          d["text"] = u.text;
          out.append(d);
        }
        return py::make_tuple(corpus.name, corpus.layout.channels, out);
      },
      py::arg("manifest"), py::arg("stem_e2va"));
  module.def(
      "read_corpus",
      [](const std::string& manifest, const std::string& stem_e2va, const std::string& split, const std::vector<std::string>& speakers,
         const std::vector<std::string>& ids, double tolerance, bool strict, const std::string& feature_set, bool context,
         const std::string& front_end_json, const std::string& cache, int threads) {
        const pipeline::Corpus corpus = manifest.empty() ? pipeline::stem_e2va(stem_e2va) : pipeline::load_manifest(manifest);
        const std::vector<pipeline::Utterance> chosen = pipeline::select_utterances(corpus, split, speakers, ids, "corpus.read");
        py::list out, skipped, warnings;
        auto common = [&](py::dict& d, const pipeline::Utterance& u) {
          d["id"] = u.id;
          d["speaker"] = u.speaker;
          d["split"] = u.split;
          d["text"] = u.text;
          d["take"] = u.take;
          d["channels"] = corpus.layout.channels;
        };
        if (feature_set.empty()) {
          for (const auto& u : chosen) {
            const pipeline::LoadedUtterance l = pipeline::load_utterance(corpus, u, 0.0, tolerance);
            py::dict d;
            common(d, u);
            d["audio"] = py::array_t<double>(py::ssize_t(l.audio.samples.size()), l.audio.samples.data());
            d["sample_rate"] = l.audio.sample_rate;
            d["visual"] = to_array(pipeline::select_channels(l.motion, corpus.layout.channels, u.id));
            d["motion_rate"] = l.motion.rate;
            out.append(d);
          }
          return py::make_tuple(out, skipped, warnings);
        }
        if (feature_set == "lda") throw py::value_error("corpus.read: 'lda' is fitted on a training split; read 'comb' and fit features.lda");
        const features::FeatureSet which = features::parse_feature_set(feature_set, "corpus.read");
        pipeline::DatasetOptions o;
        o.front_end = front_end_json.empty() ? pipeline::FrontEnd{} : pipeline::front_end_from_json(nlohmann::json::parse(front_end_json), "front_end");
        pipeline::validate(o.front_end, "front_end");
        o.policy.length_tolerance = tolerance;
        o.policy.strict = strict;
        o.cache = cache;
        o.threads = threads;
        pipeline::Dataset data;
        {
          py::gil_scoped_release release;
          data = pipeline::load_dataset(corpus, chosen, o, "corpus.read");
        }
        const auto names = pipeline::articulator_names(corpus.layout);
        for (const auto& streams : data.utterances) {
          const auto u = std::find_if(chosen.begin(), chosen.end(), [&](const auto& x) { return x.id == streams.id; });
          py::dict d;
          common(d, *u);
          d["audio"] = to_array(features::feature_matrix(streams.audio, which, context, o.front_end.audio.context));
          d["visual"] = to_array(RowMatrix(streams.visual));
          d["articulators"] = to_array(RowMatrix(streams.articulators));
          d["articulator_names"] = names;
          d["frame_rate"] = o.front_end.audio.framing.frame_rate;
          d["features"] = feature_set;
          out.append(d);
        }
        for (const auto& k : data.skipped) skipped.append(py::make_tuple(k.id, k.reason));
        for (const auto& w : data.warnings) warnings.append(w);
        return py::make_tuple(out, skipped, warnings);
      },
      py::arg("manifest"), py::arg("stem_e2va"), py::arg("split"), py::arg("speakers"), py::arg("ids"), py::arg("tolerance"),
      py::arg("strict"), py::arg("features"), py::arg("context"), py::arg("front_end"), py::arg("cache"), py::arg("threads"));
}

}  // namespace avmap::python
