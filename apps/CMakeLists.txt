find_package(CLI11 REQUIRED)
add_executable(avmap avmap.cpp hmm_commands.cpp synthetic_command.cpp features_command.cpp av_commands.cpp sweep_command.cpp corpus_command.cpp render_command.cpp stream_command.cpp adapt_command.cpp)
target_link_libraries(avmap PRIVATE avmap::pipeline avmap::io avmap::features avmap::hmm CLI11::CLI11 nlohmann_json::nlohmann_json)
target_compile_definitions(avmap PRIVATE AVMAP_VERSION="${PROJECT_VERSION}")
# One translation unit for all the command files: each includes CLI11, nlohmann-json and Eigen, whose parsing
# and instantiation are most of their compile time.
set_target_properties(avmap PROPERTIES UNITY_BUILD ON UNITY_BUILD_BATCH_SIZE 0)
# `cmake --install build` (component cli; prefix /usr/local by default) puts avmap in <prefix>/bin.
install(TARGETS avmap RUNTIME DESTINATION ${CMAKE_INSTALL_BINDIR} COMPONENT cli)
