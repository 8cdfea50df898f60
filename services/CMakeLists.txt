add_executable(caging-sim sim/main.cc)
target_link_libraries(caging-sim PRIVATE caging_io)

# The decision agents under measurement faults over seeds (docs/experiment.md).
find_package(Threads REQUIRED)
add_executable(caging-experiment experiment/main.cc)
target_link_libraries(caging-experiment PRIVATE caging_io Threads::Threads)

# Who is who in a mission (participant ids), who leads among a role's replicas, the replicas' state machines, and
# what a participant keeps across its restarts: plain values and an injected clock, no transport (unit tested).
add_library(caging_replication STATIC replication/coordinator_leadership.cc replication/environment_replica.cc
  replication/participant.cc replication/saved_state.cc replication/state_file.cc)
target_include_directories(caging_replication PUBLIC ${CMAKE_CURRENT_SOURCE_DIR})
target_link_libraries(caging_replication PUBLIC caging_core)

if(CAGING_BUILD_DDS)
  # The messages and their conversions (no transport).
  add_library(caging_wire STATIC wire/messages.cc)
  target_link_libraries(caging_wire PUBLIC caging_msgs caging_io caging_replication)
  # The participants' behaviour as nodes over a transport, and the in-process transport: no middleware, so that a
  # whole mission runs and is tested in one process.
  add_library(caging_nodes STATIC nodes/coordinator_node.cc nodes/environment_node.cc nodes/in_process_mission.cc
    nodes/period_matcher.cc
    nodes/recorder_node.cc nodes/robot_node.cc transport/in_process.cc)
  target_link_libraries(caging_nodes PUBLIC caging_wire)
  # The DDS layer: a thin RAII wrapper, the Fast DDS transport, what every process shares, and the processes.
  add_library(caging_dds STATIC dds/bus.cc dds/faults.cc dds/scheduling.cc dds/wire.cc)
  target_include_directories(caging_dds PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/dds)
  target_link_libraries(caging_dds PUBLIC caging_wire caging_nodes)
  # Fast DDS's thread-id system calls answered per thread (dds/thread_id.cc). Only Fast DDS's library refers to
  # it, and the linker takes no archive member for a shared library's references: so every program of caging_dds
  # links it as an object of its own.
  add_library(caging_thread_id OBJECT dds/thread_id.cc)
  target_link_libraries(caging_thread_id PRIVATE ${CMAKE_DL_LIBS} Threads::Threads)
  target_sources(caging_dds INTERFACE $<TARGET_OBJECTS:caging_thread_id>)
  target_link_libraries(caging_dds PUBLIC ${CMAKE_DL_LIBS} Threads::Threads)
  foreach(service robot environment coordinator launch monitor fault replay)
    add_executable(caging-${service} ${service}/main.cc)
    target_link_libraries(caging-${service} PRIVATE caging_dds)
  endforeach()
  # What the launcher records with, apart from DDS (unit tested).
  add_library(caging_launch_parts STATIC launch/child_processes.cc launch/fault_tracker.cc launch/mission_clock.cc
    launch/tick_rate_watch.cc)
  target_link_libraries(caging_launch_parts PUBLIC caging_dds)
  target_link_libraries(caging-launch PRIVATE caging_launch_parts)
endif()
