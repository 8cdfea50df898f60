# The pure core, Eigen and FCL only, no middleware; one folder per concern, each using only those above it:
#   model/     the team's state, the Robotino's dynamics, the obstacles' distances (FCL), the caging condition
#   control/   the tasks, the hierarchical QP, the controller that turns a phase's task stack into wheel torques
#   plant/     the simulated world: robots, contacts, the object
#   scene/     the resolved scene: every concern's parameters gathered, what a config file says
#   decision/  the four action phases (their task stacks, built from the scene) and the agents that choose between
#              them (DTMC, FSM)
#   mission/   one mission's control and observation, its records, measurement faults, and the experiment's
#              interval estimates
add_library(caging_core STATIC
  caging/model/caging.cc
  caging/model/obstacles.cc
  caging/model/robot_model.cc
  caging/control/controller.cc
  caging/control/hierarchy.cc
  caging/control/tasks.cc
  caging/plant/physics.cc
  caging/scene/scene.cc
  caging/decision/agents.cc
  caging/decision/phases.cc
  caging/mission/fault_spec.cc
  caging/mission/measurement_faults.cc
  caging/mission/mission.cc
  caging/mission/mission_control.cc
  caging/mission/mission_recorder.cc
  caging/mission/mission_types.cc
  caging/mission/statistics.cc)
target_include_directories(caging_core PUBLIC ${CMAKE_CURRENT_SOURCE_DIR})
target_link_libraries(caging_core PUBLIC Eigen3::Eigen fcl)

# Files and flags, over the core:
#   io/         the scene config (protobuf text format), the command line, a run's summary and log
#   recording/  the MCAP recording of a run, written and read back for playing it again
add_library(caging_io STATIC
  caging/io/command_line.cc
  caging/io/config.cc
  caging/io/run_output.cc
  caging/recording/mcap_reader.cc
  caging/recording/mcap_writer.cc
  caging/recording/run_playback.cc
  caging/recording/run_recording.cc)
target_link_libraries(caging_io PUBLIC caging_core caging_proto PRIVATE CLI11::CLI11)
