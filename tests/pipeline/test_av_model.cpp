// The audio-visual bundle: save → load gives bit-identical predictions, with
// default and with non-default front-end settings, and synthesis uses the
// bundle's front end; the front end's JSON round trip; version 1 bundles.
#include "avmap/pipeline/av_model_file.hpp"

#include "avmap/io/npy.hpp"
#include "avmap/pipeline/adaptation.hpp"
#include "avmap/kernels/error.hpp"
#include "test_support.hpp"
#include "tiny_corpus.hpp"
#include "tiny_model.hpp"

#include <catch2/catch.hpp>
#include <algorithm>
#include <functional>
#include <nlohmann/json.hpp>

using namespace avmap;
using namespace avmap::pipeline;

namespace {

FrontEnd unusual_front_end() {
  FrontEnd f;
  auto& a = f.audio;
  f.sample_rate = 8000.0;
  a.framing.frame_rate = 50.0;
  a.framing.window_hops = 3.0;
  a.framing.preemphasis = 0.9;
  a.framing.hamming = false;
  a.order = 10;
  a.mfcc.coefficients = 10;
  a.mfcc.channels = 16;
  a.mfcc.lifter = 0;
  a.mfcc.floor = 0.5;
  a.mfcc.fft_length = 1024;
  a.pcbf.bands = 10;
  a.pcbf.floor = 1e-8;
  a.pcbf.fft_length = 1024;
  a.pitch.min_f0 = 80.0;
  a.pitch.max_f0 = 300.0;
  a.pitch.threshold = 0.2;
  a.context = 3;
  return f;
}

struct Trained {
  Corpus corpus;
  Dataset train, test;
  AvModel model;
};

Trained train(const FrontEnd& front_end, const std::string& features, hmm::MappingMethod method, const std::string& name) {
  Trained t;
  t.corpus = load_manifest(test::make_tiny_corpus(test::temp_dir(name)));
  DatasetOptions d;
  d.front_end = front_end;
  t.train = load_dataset(t.corpus, t.corpus.select("train"), d, "test");
  t.test = load_dataset(t.corpus, t.corpus.select("test"), d, "test");
  t.model = train_av_model(t.train, t.corpus, d, test::tiny_model_options(features, method));
  return t;
}

void check_round_trip(const Trained& t, const std::string& name) {
  const auto path = test::temp_dir(name) / "model.npz";
  save_av_model(path, t.model);
  const AvModel back = load_av_model(path);
  CHECK(back.front_end == t.model.front_end);
  CHECK(back.layout == t.model.layout);
  CHECK(back.features == t.model.features);
  CHECK(back.trained_on == t.model.trained_on);
  for (const auto& u : t.test.utterances) {
    const AvModel::Prediction a = t.model.predict(u.audio), b = back.predict(u.audio);
    CHECK(a.components == b.components);  // bit for bit
    CHECK(a.positions == b.positions);
    CHECK(a.articulators == b.articulators);
  }
  // Synthesis from a recording rebuilds the features with the bundle's own front end.
  const Utterance u = t.corpus.select("test").front();
  const io::Audio audio = io::read_audio(u.audio);
  const AvModel::Prediction from_audio = back.predict(audio, u.id);
  const AvModel::Prediction from_features = back.predict(extract_audio_features(back.front_end, audio, u.id));
  CHECK(from_audio.components == from_features.components);
  CHECK(from_audio.components.rows() == frame_count(back.front_end, audio.seconds()));
}

}  // namespace

TEST_CASE("front-end settings round-trip through JSON and are validated", "[pipeline][front_end]") {
  const FrontEnd f = unusual_front_end();
  CHECK(front_end_from_json(to_json(f), "t") == f);
  CHECK_FALSE(f == FrontEnd{});
  CHECK(front_end_from_json(to_json(FrontEnd{}), "t") == FrontEnd{});
  nlohmann::json j = to_json(f);
  j.erase("hamming");
  CHECK_THROWS_WITH(front_end_from_json(j, "m.npz"), Catch::Contains("m.npz: front-end settings are invalid"));
  FrontEnd bad;
  bad.audio.order = 0;
  CHECK_THROWS_WITH(validate(bad, "train"), Catch::Contains("train: LPC order = 0"));
  bad = {};
  bad.audio.mfcc.coefficients = 30;
  CHECK_THROWS_WITH(validate(bad, "train"), Catch::Contains("MFCC coefficients = 30"));
  bad = {};
  bad.audio.mfcc.fft_length = 1000;
  CHECK_THROWS_WITH(validate(bad, "train"), Catch::Contains("a power of two"));
  bad = {};
  bad.sample_rate = std::nan("");
  CHECK_THROWS_WITH(validate(bad, "train"), Catch::Contains("sample rate = nan"));
  CHECK(feature_dims(f, "comb", true, 0) == 3 * (2 + 10 + 10 + 10 + 10));
  CHECK(feature_dims(f, "lda", true, 7) == 7);
  CHECK_THROWS_WITH(check_feature_set_name("plp", "train"), Catch::Contains("expected one of pp, lpc, lsf, mfcc, pcbf, comb, lda"));
}

TEST_CASE("a bundle predicts bit-identically after save and load, for every method", "[pipeline][av_model]") {
  for (auto method : {hmm::MappingMethod::rhmm, hmm::MappingMethod::lms, hmm::MappingMethod::hmmi}) {
    const std::string name = "bundle_" + std::string(hmm::to_string(method));
    INFO(name);
    const Trained t = train(FrontEnd{}, "lpc", method, name);
    CHECK(t.model.trained_on.size() == 4);
    check_round_trip(t, name);
  }
}

TEST_CASE("an adapted bundle applies its transform and round-trips bit for bit", "[pipeline][av_model][adaptation]") {
  Trained t = train(FrontEnd{}, "lpc", hmm::MappingMethod::lms, "bundle_adapted");
  std::vector<const features::AudioFeatures*> audio;
  for (const auto& u : t.test.utterances) audio.push_back(&u.audio);
  AdaptationOptions o;
  o.max_iterations = 5;
  const AudioAdaptation a = estimate_adaptation(t.model, audio, o, "the test split");
  CHECK(a.iterations >= 1);
  CHECK(a.decreases == 0);
  CHECK(a.log_likelihood_after >= a.log_likelihood_before);
  CHECK(a.frames == t.test.frames());
  // At most `seconds` of audio: the recordings in order, the last one cut.
  o.seconds = 0.5;
  CHECK(estimate_adaptation(t.model, audio, o, "half a second").frames == long(std::ceil(0.5 * t.model.front_end.audio.framing.frame_rate)));
  const AvModel plain = t.model;
  t.model.adaptation = a;
  const auto& u = t.test.utterances.front();
  // The mapper synthesises from the transformed input vectors.
  const RowMatrix x = plain.audio_vectors(u.audio);
  CHECK(t.model.predict(u.audio).components == t.model.mapper.synthesize(a.transform.apply(x)));
  CHECK_FALSE(t.model.predict(u.audio).components == plain.predict(u.audio).components);
  check_round_trip(t, "bundle_adapted");
  const auto path = test::temp_dir("bundle_adapted") / "model.npz";
  const AvModel back = load_av_model(path);
  REQUIRE(back.adaptation.has_value());
  CHECK(back.adaptation->transform.matrix == a.transform.matrix);
  CHECK(back.adaptation->transform.offset == a.transform.offset);
  CHECK(back.adaptation->source == "the test split");
  CHECK(back.adaptation->log_likelihood_after == a.log_likelihood_after);
  CHECK(back.adaptation->iterations == a.iterations);
  // Adapting an adapted bundle starts from its unadapted input.
  CHECK(estimate_adaptation(t.model, audio, {}, "again").transform.matrix == estimate_adaptation(plain, audio, {}, "again").transform.matrix);
  o.seconds = -1.0;
  CHECK_THROWS_WITH(estimate_adaptation(plain, audio, o, "x"), Catch::Contains("seconds must be ≥ 0"));
  // MAP, the transform then MAP, and MLLR: the adapted means (and MLLR's transform) travel with the bundle and
  // synthesis uses them.
  for (const AdaptationMethod method :
       {AdaptationMethod::map, AdaptationMethod::cmllr_map, AdaptationMethod::mllr, AdaptationMethod::mllr_variances}) {
    CAPTURE(to_string(method));
    AdaptationOptions m;
    m.method = method;
    m.form = hmm::TransformForm::diagonal;
    m.max_iterations = 5;
    t.model.adaptation = estimate_adaptation(plain, audio, m, "the test split");
    REQUIRE(t.model.adaptation->adapts_means());
    CHECK(t.model.adaptation->decreases == 0);
    CHECK(t.model.adaptation->log_likelihood_after > t.model.adaptation->log_likelihood_before);
    CHECK(t.model.predict(u.audio).components ==
          t.model.adaptation->mapper.synthesize(t.model.adaptation->transform.apply(plain.audio_vectors(u.audio))));
    check_round_trip(t, "bundle_adapted_map");
    const AvModel again = load_av_model(test::temp_dir("bundle_adapted_map") / "model.npz");
    CHECK(again.adaptation->audio_means == t.model.adaptation->audio_means);
    CHECK(again.adaptation->method == method);
    CHECK(again.adaptation->mean_transform == t.model.adaptation->mean_transform);
    const bool mllr = method == AdaptationMethod::mllr || method == AdaptationMethod::mllr_variances;
    CHECK(mllr == (again.adaptation->mean_transform.size() > 0));
    CHECK(again.adaptation->variance_transform == t.model.adaptation->variance_transform);
    CHECK((method == AdaptationMethod::mllr_variances) == (again.adaptation->variance_transform.size() > 0));
    CHECK(again.mapper.audio.means == plain.mapper.audio.means);  // the bundle keeps the trained mapper
  }
}

TEST_CASE("VTLN picks the warp of a voice resampled to a shorter vocal tract, and the adapted bundle reads at it",
          "[pipeline][av_model][adaptation][vtln]") {
  Trained t = train(FrontEnd{}, "mfcc", hmm::MappingMethod::lms, "bundle_vtln");
  const AvModel plain = t.model;
  // The test split's audio with every frequency scaled by s: resampled from 16 kHz to 16/s kHz and read as
  // 16 kHz (shorter by s, its F0 and formants higher by s).
  const auto scaled = [&](double s) {
    std::vector<Recording> recordings;
    for (const Utterance& u : t.corpus.select("test"))
      recordings.push_back({u.id, u.id + " scaled", [&t, u, s] {
                              io::Audio a = utterance_recording(t.corpus, u).read();
                              a.samples = io::resample(a.samples, a.sample_rate, a.sample_rate / s);
                              return a;
                            }});
    return recordings;
  };
  AdaptationOptions o;
  o.vtln = true;
  o.method = AdaptationMethod::none;
  for (const double s : {1.0, 1.1, 0.9}) {
    CAPTURE(s);
    const AudioAdaptation a = adapt_to_recordings(plain, scaled(s), o, "scaled");
    CHECK(a.vtln);
    CHECK(a.warp == Approx(s).margin(0.021));
    REQUIRE(a.warps.size() == 21);
    CHECK(a.log_likelihood_after == *std::max_element(a.warp_log_likelihoods.begin(), a.warp_log_likelihoods.end()));
    CHECK(a.log_likelihood_before == a.warp_log_likelihoods[10]);  // at 1
  }
  // VTLN then CMLLR on the warped input: the bundle's front end reads at the warp, everywhere.
  o.method = AdaptationMethod::cmllr;
  o.max_iterations = 5;
  const std::vector<Recording> voice = scaled(1.1);
  t.model.adapt(adapt_to_recordings(plain, voice, o, "scaled"));
  const AudioAdaptation& a = *t.model.adaptation;
  CHECK(t.model.front_end.audio.warp == a.warp);
  CHECK(a.warp != 1.0);
  CHECK(a.log_likelihood_after > a.warp_log_likelihoods[std::size_t(std::find(a.warps.begin(), a.warps.end(), a.warp) - a.warps.begin())]);
  const io::Audio audio = voice.front().read();
  FrontEnd warped;
  warped.audio.warp = a.warp;
  const AvModel::Prediction p = t.model.predict(audio, "scaled");
  CHECK(p.components == t.model.mapper.synthesize(a.transform.apply(plain.audio_vectors(extract_audio_features(warped, audio, "x")))));
  CHECK_FALSE(p.components == plain.predict(audio, "scaled").components);
  check_round_trip(t, "bundle_vtln");
  const AvModel back = load_av_model(test::temp_dir("bundle_vtln") / "model.npz");
  CHECK(back.adaptation->warp == a.warp);
  CHECK(back.adaptation->warp_log_likelihoods == a.warp_log_likelihoods);
  CHECK(back.predict(audio, "scaled").components == p.components);
  // Adapting again starts from the unwarped front end; unadapted() is the trained bundle.
  CHECK(t.model.unadapted().front_end == plain.front_end);
  CHECK(adapt_to_recordings(t.model, voice, o, "scaled").transform.matrix == a.transform.matrix);
  // Features at one warp cannot serve VTLN; "none" is VTLN alone.
  std::vector<const features::AudioFeatures*> audio_features;
  for (const auto& u : t.test.utterances) audio_features.push_back(&u.audio);
  CHECK_THROWS_WITH(estimate_adaptation(plain, audio_features, o, "x"), Catch::Contains("VTLN needs the audio at every warp"));
  AdaptationOptions none;
  none.method = AdaptationMethod::none;
  CHECK_THROWS_WITH(estimate_adaptation(plain, audio_features, none, "x"), Catch::Contains("'none' is VTLN alone"));
  // A bundle whose front end's warp is not its adaptation's is refused.
  AvModel inconsistent = t.model;
  inconsistent.front_end.audio.warp = 1.0;
  save_av_model(test::temp_dir("bundle_vtln") / "bad.npz", inconsistent);
  CHECK_THROWS_WITH(load_av_model(test::temp_dir("bundle_vtln") / "bad.npz"), Catch::Contains("the front end's VTLN warp is 1, its adaptation's"));
  // Crafted headers: a warp outside the range, a grid whose lengths disagree, regression classes without their arrays.
  const auto craft = [&](const std::string& name, const std::function<void(nlohmann::json&)>& edit) {
    const auto dir = test::temp_dir("bundle_vtln");
    auto arrays = io::read_npz(dir / "model.npz");
    nlohmann::json meta = nlohmann::json::parse(arrays.at("meta").to_bytes_string("t"));
    edit(meta);
    std::vector<std::pair<std::string, std::string>> members;
    members.emplace_back("meta", io::format_npy_bytes(meta.dump()));
    for (const auto& [member, array] : arrays)
      if (member != "meta") members.emplace_back(member, io::format_npy(reinterpret_cast<const double*>(array.data.data()), array.shape));
    io::write_npz(dir / name, members);
    return dir / name;
  };
  CHECK_THROWS_WITH(load_av_model(craft("warp.npz", [](nlohmann::json& m) { m["front_end"]["warp"] = m["adaptation"]["warp"] = 5.0; })),
                    Catch::Contains("VTLN warp = 5"));
  CHECK_THROWS_WITH(load_av_model(craft("grid.npz", [](nlohmann::json& m) { m["adaptation"]["warps"].push_back(1.3); })),
                    Catch::Contains("VTLN grid has 22 warps and 21 log-likelihoods"));
  CHECK_THROWS_AS(load_av_model(craft("classes.npz", [](nlohmann::json& m) { m["adaptation"]["classes"] = 3; })), Error);
  CHECK_THROWS_AS(load_av_model(craft("classes_many.npz", [](nlohmann::json& m) { m["adaptation"]["classes"] = 1 << 20; })), Error);
}

TEST_CASE("a bundle with non-default front-end settings predicts the same after a round trip", "[pipeline][av_model]") {
  const Trained t = train(unusual_front_end(), "lda", hmm::MappingMethod::hmmi, "bundle_unusual");
  REQUIRE(t.model.lda.has_value());
  CHECK(t.model.lda->projection.rows() == feature_dims(unusual_front_end(), "comb", true, 0));
  CHECK(t.train.utterances.front().visual.rows() == frame_count(unusual_front_end(), 1.5));  // 50 frames/s
  check_round_trip(t, "bundle_unusual");
  // It has learnt something: the mouth height of unseen utterances follows the truth.
  const AvEvaluation e = evaluate_av_model(t.model, t.test, false);
  CHECK(e.articulators.pooled.correlation(0) > 0.5);
  // The truth's articulators are measured from its visual vector as the prediction's are.
  CHECK(e.articulators.per_sentence.size() == 2);
}

TEST_CASE("a version 1 bundle (sample rate, frame rate and context only) is read with the defaults of its time", "[pipeline][av_model]") {
  const Trained t = train(FrontEnd{}, "lpc", hmm::MappingMethod::lms, "bundle_v1");
  const auto dir = test::temp_dir("bundle_v1");
  save_av_model(dir / "v2.npz", t.model);
  // Rewrite the header as version 1 wrote it.
  auto arrays = io::read_npz(dir / "v2.npz");
  nlohmann::json meta = nlohmann::json::parse(arrays.at("meta").to_bytes_string("t"));
  std::vector<std::pair<std::size_t, std::size_t>> columns;
  for (const auto& d : articulator_definitions(t.model.layout)) columns.emplace_back(d.plus, d.minus);
  nlohmann::json v1 = {{"format", "avmap-av-model"}, {"version", 1}, {"features", "lpc"}, {"context", true}, {"context_offset", 5},
                       {"sample_rate", 16000.0}, {"frame_rate", 60.0}, {"motion_format", "csv"},
                       {"visual_channels", t.model.layout.channels}, {"articulators", articulator_names(t.model.layout)},
                       {"articulator_columns", columns}};
  std::vector<std::pair<std::string, std::string>> members;
  members.emplace_back("meta", io::format_npy_bytes(v1.dump()));
  for (const auto& [name, array] : arrays) {
    if (name == "meta") continue;
    if (array.descr.rfind("|S", 0) == 0) members.emplace_back(name, io::format_npy_bytes(array.to_bytes_string("t")));
    else if (array.descr == "<f8") members.emplace_back(name, io::format_npy(reinterpret_cast<const double*>(array.data.data()), array.shape));
    else members.emplace_back(name, io::format_npy(reinterpret_cast<const std::int64_t*>(array.data.data()), array.shape));
  }
  io::write_npz(dir / "v1.npz", members);
  const AvModel old = load_av_model(dir / "v1.npz");
  CHECK(old.front_end == FrontEnd{});
  CHECK(old.layout == t.model.layout);
  const auto& u = t.test.utterances.front();
  CHECK(old.predict(u.audio).components == t.model.predict(u.audio).components);
}
