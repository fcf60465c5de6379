add_library(avmap_io
  src/files.cpp
  src/csv.cpp
  src/npy.cpp
  src/model_file.cpp
  src/sequences_file.cpp
  src/mapper_file.cpp
  src/transform_file.cpp
  src/audio.cpp
  src/motion.cpp
  src/video.cpp
)
target_include_directories(avmap_io PUBLIC include)
target_link_libraries(avmap_io PUBLIC avmap::hmm avmap::features PRIVATE PkgConfig::LIBZIP PkgConfig::SNDFILE PkgConfig::SOXR PkgConfig::MATIO ZLIB::ZLIB nlohmann_json::nlohmann_json fmt::fmt)
add_library(avmap::io ALIAS avmap_io)
set_target_properties(avmap_io PROPERTIES UNITY_BUILD ON UNITY_BUILD_BATCH_SIZE 0)  # one translation unit: Eigen parsed once
