// Feature-cache entries: the archive, then its matrices as an utterance's
// streams under a front end and layout (what load_dataset trusts on a hit).
#include "avmap/pipeline/dataset.hpp"
#include "avmap/pipeline/feature_cache.hpp"
#include "fuzz_support.hpp"

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  using namespace avmap;
  static const pipeline::Corpus corpus = [] {
    pipeline::Corpus c;
    c.name = "fuzz";
    c.motion_format = "stem-e2va";
    c.layout = pipeline::builtin_layout("stem-e2va");
    return c;
  }();
  static const auto folder = fuzz::scratch() / "cache";
  static const pipeline::FeatureCache cache(folder);
  const auto input = fuzz::as_file(data, size, ".npz");
  std::filesystem::rename(input, cache.path_of("entry"));
  fuzz::refuse_only_with_error([&] {
    std::string problem;
    if (auto entry = cache.load("entry", &problem)) {
      for (const pipeline::FrontEnd& f : {pipeline::FrontEnd{}, [] {
             pipeline::FrontEnd g;
             g.audio.order = 2;
             g.audio.mfcc.coefficients = 1;
             g.audio.pcbf.bands = 1;
             return g;
           }()})
        pipeline::streams_from_cache_entry(*entry, corpus, f);
    }
  });
  return 0;
}
