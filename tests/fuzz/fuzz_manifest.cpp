// Corpus manifests (JSON): keys, types, layouts, paths.
#include "avmap/pipeline/corpus.hpp"
#include "fuzz_support.hpp"

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  using namespace avmap;
  const auto path = fuzz::as_file(data, size, ".json");
  fuzz::refuse_only_with_error([&] {
    const pipeline::Corpus c = pipeline::load_manifest(path);
    c.select("train");
    pipeline::articulator_definitions(c.layout);
  });
  return 0;
}
