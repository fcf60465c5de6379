add_library(avmap_features
  src/metrics.cpp
  src/synthetic.cpp
  src/framing.cpp
  src/lpc.cpp
  src/spectral.cpp
  src/pitch.cpp
  src/transforms.cpp
  src/audio_features.cpp
  src/vtln.cpp
  src/visual.cpp
)
target_include_directories(avmap_features PUBLIC include)
target_link_libraries(avmap_features PUBLIC avmap::kernels)
add_library(avmap::features ALIAS avmap_features)
set_target_properties(avmap_features PROPERTIES UNITY_BUILD ON UNITY_BUILD_BATCH_SIZE 0)  # one translation unit: Eigen parsed once
