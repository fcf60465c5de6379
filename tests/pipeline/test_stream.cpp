// Streaming synthesis from samples: with a lag and pitch look-ahead as long
// as the recording it is AvModel::predict bit for bit (at the model's rate
// and through the resampler, for every method and feature set); chunks of
// any size give the same output; latency is reported; bad input is refused.
#include "avmap/pipeline/stream.hpp"

#include "avmap/pipeline/adaptation.hpp"

#include "avmap/kernels/error.hpp"
#include "test_support.hpp"
#include "tiny_corpus.hpp"
#include "tiny_model.hpp"

#include <catch2/catch.hpp>

using namespace avmap;
using namespace avmap::pipeline;

namespace {

AvModel train(const std::string& features, hmm::MappingMethod method, const std::string& name) {
  const Corpus corpus = load_manifest(test::make_tiny_corpus(test::temp_dir(name)));
  DatasetOptions d;
  const Dataset train = load_dataset(corpus, corpus.select("train"), d, "test");
  return train_av_model(train, corpus, d, test::tiny_model_options(features, method));
}

io::Audio test_audio(const std::string& name) {
  const Corpus corpus = load_manifest(test::make_tiny_corpus(test::temp_dir(name)));
  return io::read_audio(corpus.select("test").front().audio);
}

void check_same(const AvModel::Prediction& a, const AvModel::Prediction& b) {
  REQUIRE(a.components.rows() == b.components.rows());
  CHECK(a.components == b.components);  // bit for bit
  CHECK(a.positions == b.positions);
  CHECK(a.articulators == b.articulators);
}

}  // namespace

TEST_CASE("a stream with a lag as long as the recording is offline synthesis bit for bit", "[pipeline][stream]") {
  const io::Audio audio16 = test_audio("stream_audio");
  const io::Audio audio48{io::resample(audio16.samples, 16000.0, 48000.0), 48000.0};
  for (const auto& [features, method] : {std::pair{"lda", hmm::MappingMethod::hmmi}, std::pair{"comb", hmm::MappingMethod::lms},
                                         std::pair{"mfcc", hmm::MappingMethod::rhmm}, std::pair{"pp", hmm::MappingMethod::lms}}) {
    CAPTURE(features, hmm::to_string(method));
    const AvModel model = train(features, method, std::string("stream_") + features);
    for (const io::Audio* audio : {&audio16, &audio48}) {
      CAPTURE(audio->sample_rate);
      const AvModel::Prediction offline = model.predict(*audio, "test");
      StreamOptions o;
      o.lag = int(offline.components.rows());
      check_same(stream_recording(model, *audio, o, 4096), offline);
      check_same(stream_recording(model, *audio, o, 333), offline);
    }
  }
}

TEST_CASE("a stream's output does not depend on the chunk sizes", "[pipeline][stream]") {
  const io::Audio audio16 = test_audio("stream_audio");
  const io::Audio audio48{io::resample(audio16.samples, 16000.0, 48000.0), 48000.0};
  for (auto method : {hmm::MappingMethod::rhmm, hmm::MappingMethod::lms, hmm::MappingMethod::hmmi}) {
    CAPTURE(hmm::to_string(method));
    const AvModel model = train("lda", method, "stream_chunks");
    for (const io::Audio* audio : {&audio16, &audio48}) {
      StreamOptions o;
      o.lag = 3;
      o.pitch_lookahead = 2;
      const AvModel::Prediction whole = stream_recording(model, *audio, o, audio->samples.size());
      REQUIRE(whole.components.rows() == model.predict(*audio, "test").components.rows());
      for (std::size_t chunk : {std::size_t(1), std::size_t(7), std::size_t(160), std::size_t(4097)}) {
        CAPTURE(chunk);
        check_same(stream_recording(model, *audio, o, chunk), whole);
      }
    }
  }
}

TEST_CASE("a stream reports its latency and refuses bad input", "[pipeline][stream]") {
  const AvModel model = train("lda", hmm::MappingMethod::lms, "stream_latency");
  StreamOptions o;
  o.lag = 6;
  AudioStream s(model, 16000.0, o);
  const StreamLatency l = s.latency();
  CHECK(l.lag_frames == 6);
  CHECK(l.pitch_frames == 6);
  CHECK(l.context_frames == model.front_end.audio.context);
  CHECK(l.window_seconds > 0.0);
  CHECK(l.seconds() == Approx((6 + 6 + 5) / 60.0 + l.window_seconds));
  const std::vector<double> bad = {0.0, std::nan("")};
  CHECK_THROWS_WITH(s.push(bad), Catch::Contains("NaN"));
  AudioStream empty(model, 16000.0, o);
  CHECK_THROWS_WITH(empty.finish(), Catch::Contains("empty"));
  AudioStream short_one(model, 16000.0, o);
  short_one.push(std::vector<double>(800, 0.01));  // 50 ms: 3 frames
  CHECK_THROWS_WITH(short_one.finish(), Catch::Contains("too short"));
  o.lag = -1;
  CHECK_THROWS_WITH(AudioStream(model, 16000.0, o), Catch::Contains("at least 0"));
  CHECK_THROWS_WITH(AudioStream(model, 10.0, StreamOptions{}), Catch::Contains("outside"));
}

TEST_CASE("a stream with an adapted bundle is offline synthesis with its transform", "[pipeline][stream][adaptation]") {
  const io::Audio audio = test_audio("stream_adapted_audio");
  AvModel model = train("lpc", hmm::MappingMethod::lms, "stream_adapted");
  const AvModel::Prediction plain = model.predict(audio, "test");
  const features::AudioFeatures f = extract_audio_features(model.front_end, audio, "test");
  model.adaptation = estimate_adaptation(model, {&f}, {}, "the test recording");
  const AvModel::Prediction offline = model.predict(audio, "test");
  CHECK_FALSE(offline.components == plain.components);  // the transform is applied
  StreamOptions o;
  o.lag = int(offline.components.rows());
  check_same(stream_recording(model, audio, o, 1000), offline);
  // VTLN in front: the stream's analyser reads at the bundle's warp, as offline synthesis does.
  AvModel warped = train("mfcc", hmm::MappingMethod::lms, "stream_adapted_vtln");
  const features::WarpableAudioFeatures w = warpable_audio_features(warped.front_end, audio, "test");
  AdaptationOptions vtln;
  vtln.vtln = true;
  vtln.warp_low = vtln.warp_high = 0.9;  // a warp the stream must apply
  warped.adapt(estimate_adaptation(warped, std::vector{&w}, vtln, "the test recording"));
  REQUIRE(warped.front_end.audio.warp == 0.9);
  const AvModel::Prediction at_warp = warped.predict(audio, "test");
  CHECK_FALSE(at_warp.components == warped.unadapted().predict(audio, "test").components);
  check_same(stream_recording(warped, audio, o, 1000), at_warp);
}
