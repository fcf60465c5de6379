add_library(avmap_pipeline
  src/front_end.cpp
  src/visual_layout.cpp
  src/corpus.cpp
  src/utterance.cpp
  src/corpus_check.cpp
  src/feature_cache.cpp
  src/dataset.cpp
  src/av_model.cpp
  src/av_model_file.cpp
  src/adaptation.cpp
  src/speaker_adaptive_training.cpp
  src/vtln_training.cpp
  src/sweep_grid.cpp
  src/sweep_file.cpp
  src/sweep.cpp
  src/synthetic_experiment.cpp
  src/distributed.cpp
  src/render.cpp
  src/stream.cpp
)
target_include_directories(avmap_pipeline PUBLIC include)
target_link_libraries(avmap_pipeline PUBLIC avmap::io avmap::hmm avmap::features nlohmann_json::nlohmann_json PRIVATE fmt::fmt TBB::tbb)
add_library(avmap::pipeline ALIAS avmap_pipeline)
if(AVMAP_MPI)
  target_link_libraries(avmap_pipeline PRIVATE MPI::MPI_CXX)
  target_compile_definitions(avmap_pipeline PRIVATE AVMAP_HAVE_MPI)
endif()
set_target_properties(avmap_pipeline PROPERTIES UNITY_BUILD ON UNITY_BUILD_BATCH_SIZE 0)  # one translation unit: Eigen parsed once
