add_library(avmap_features
  src/metrics.cpp
  src/synthetic.cpp
  src/framing.cpp
  src/lpc.cpp
  src/spectral.cpp
  src/pitch.cpp
  src/transforms.cpp
  src/audio_features.cpp
  src/visual.cpp
)
target_include_directories(avmap_features PUBLIC include)
target_link_libraries(avmap_features PUBLIC avmap::kernels)
add_library(avmap::features ALIAS avmap_features)
