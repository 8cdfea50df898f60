# The pure core: model, tasks, hierarchy, phases, agents, plant, mission. Eigen and FCL only, no middleware.
add_library(caging_core STATIC
  caging/agents.cc
  caging/caging.cc
  caging/controller.cc
  caging/hierarchy.cc
  caging/mission.cc
  caging/mission_control.cc
  caging/mission_recorder.cc
  caging/measurement_faults.cc
  caging/mission_types.cc
  caging/obstacles.cc
  caging/phases.cc
  caging/physics.cc
  caging/robot_model.cc
  caging/statistics.cc
  caging/tasks.cc)
target_include_directories(caging_core PUBLIC ${CMAKE_CURRENT_SOURCE_DIR})
target_link_libraries(caging_core PUBLIC Eigen3::Eigen fcl)

# Files and flags: the scene config (protobuf text format), run outputs (summary, log, the MCAP recording, read
# back for playing it again) and the command line.
add_library(caging_io STATIC
  caging/command_line.cc
  caging/config.cc
  caging/mcap_reader.cc
  caging/mcap_writer.cc
  caging/run_output.cc
  caging/run_playback.cc
  caging/run_recording.cc)
target_link_libraries(caging_io PUBLIC caging_core caging_proto)
