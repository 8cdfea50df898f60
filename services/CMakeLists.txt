add_executable(caging-sim sim/main.cc)
target_link_libraries(caging-sim PRIVATE caging_io)
