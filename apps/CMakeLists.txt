find_package(CLI11 REQUIRED)
add_executable(avmap avmap.cpp hmm_commands.cpp)
target_link_libraries(avmap PRIVATE avmap::io avmap::hmm CLI11::CLI11)
