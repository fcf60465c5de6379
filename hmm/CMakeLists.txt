add_library(avmap_hmm
  src/model.cpp
  src/sequences.cpp
  src/emissions.cpp
  src/forward_backward.cpp
  src/initialize.cpp
  src/accumulator.cpp
  src/e_step.cpp
  src/density_bound.cpp
  src/statistics.cpp
  src/reduction.cpp
  src/maximization.cpp
  src/inference.cpp
  src/baum_welch.cpp
  src/sample.cpp
  src/lms_regression.cpp
  src/delta_trajectory.cpp
  src/joint_precisions.cpp
  src/hmmi_em.cpp
  src/synthesis.cpp
  src/cross_modal.cpp
  src/streaming.cpp
  src/threads.cpp
  src/chain_inference.cpp
  src/cmllr.cpp
  src/map_adaptation.cpp
  src/mllr.cpp
  src/mean_em.cpp
)
target_include_directories(avmap_hmm PUBLIC include)
target_link_libraries(avmap_hmm PUBLIC avmap::kernels TBB::tbb)
add_library(avmap::hmm ALIAS avmap_hmm)
set_target_properties(avmap_hmm PROPERTIES UNITY_BUILD ON UNITY_BUILD_BATCH_SIZE 0)  # one translation unit: Eigen parsed once
