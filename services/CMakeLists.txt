add_executable(caging-sim sim/main.cc)
target_link_libraries(caging-sim PRIVATE caging_io)

# The decision agents under measurement faults over seeds (docs/experiment.md).
find_package(Threads REQUIRED)
add_executable(caging-experiment experiment/main.cc)
target_link_libraries(caging-experiment PRIVATE caging_io Threads::Threads)

if(CAGING_BUILD_DDS)
  # The DDS layer: a thin RAII wrapper, the wire conversions, and the processes.
  add_library(caging_dds STATIC dds/bus.cc dds/faults.cc dds/wire.cc)
  target_include_directories(caging_dds PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/dds)
  target_link_libraries(caging_dds PUBLIC caging_msgs caging_io)
  foreach(service robot environment coordinator launch monitor fault replay)
    add_executable(caging-${service} ${service}/main.cc)
    target_link_libraries(caging-${service} PRIVATE caging_dds)
  endforeach()
  # What the launcher records with, apart from DDS (unit tested).
  add_library(caging_launch_parts STATIC launch/fault_tracker.cc launch/period_matcher.cc)
  target_link_libraries(caging_launch_parts PUBLIC caging_dds)
  target_link_libraries(caging-launch PRIVATE caging_launch_parts)
endif()
