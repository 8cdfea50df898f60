find_package(GTest 1.12 REQUIRED)
include(GoogleTest)
# What the tests of every kind share (test_files.h).
include_directories(${CMAKE_CURRENT_SOURCE_DIR})

# Unit tests of the core, in the core's folders (common/caging/<folder> -> unit/<folder>): each derivative against
# finite differences, the invariants of the model, the hierarchy and the agents, the caging oracle, the config
# loader, the MCAP writer and reader and a run's recording.
add_executable(caging_unit_tests
  unit/model/test_caging.cc
  unit/model/test_obstacles.cc
  unit/model/test_robot_model.cc
  unit/control/test_hierarchy.cc
  unit/control/test_tasks.cc
  unit/plant/test_physics.cc
  unit/decision/test_agents.cc
  unit/decision/test_phases.cc
  unit/mission/test_measurement_faults.cc
  unit/mission/test_statistics.cc
  unit/io/test_command_line.cc
  unit/io/test_config.cc
  unit/io/test_run_output.cc
  unit/recording/test_mcap_reader.cc
  unit/recording/test_mcap_writer.cc)
target_link_libraries(caging_unit_tests PRIVATE caging_io GTest::gtest_main)
target_compile_definitions(caging_unit_tests PRIVATE CAGING_CONFIG_DIR="${PROJECT_SOURCE_DIR}/config")
gtest_discover_tests(caging_unit_tests PROPERTIES LABELS unit)

# Participant ids, the replicas' leadership state machines on the tests' own clock, the saved states.
add_executable(caging_replication_unit_tests unit/replication/test_coordinator_leadership.cc
  unit/replication/test_environment_replica.cc unit/replication/test_lead.cc unit/replication/test_participant.cc
  unit/replication/test_saved_state.cc)
target_link_libraries(caging_replication_unit_tests PRIVATE caging_replication GTest::gtest_main)
gtest_discover_tests(caging_replication_unit_tests PROPERTIES LABELS unit)

# The control step and the plant step must not touch the heap: malloc and operator new are counted.
add_executable(caging_allocation_tests unit/mission/test_no_allocation.cc)
target_link_libraries(caging_allocation_tests PRIVATE caging_io GTest::gtest)
target_compile_definitions(caging_allocation_tests PRIVATE CAGING_CONFIG_DIR="${PROJECT_SOURCE_DIR}/config")
gtest_discover_tests(caging_allocation_tests PROPERTIES LABELS unit)

# End to end: caging-sim run as a user runs it, on every shipped scene, with both agents; bad input refused; its
# recording; caging-experiment on a handful of seeds.
add_executable(caging_e2e_tests e2e/test_sim_missions.cc e2e/test_sim_bad_input.cc e2e/test_sim_recording.cc
  e2e/test_experiment.cc e2e/test_priority_on_recordings.cc bench/two_pass_baseline.cc)
target_link_libraries(caging_e2e_tests PRIVATE caging_io GTest::gtest_main)
target_compile_definitions(caging_e2e_tests PRIVATE
  CAGING_SIM_BINARY="$<TARGET_FILE:caging-sim>"
  CAGING_EXPERIMENT_BINARY="$<TARGET_FILE:caging-experiment>"
  CAGING_CONFIG_DIR="${PROJECT_SOURCE_DIR}/config")
add_dependencies(caging_e2e_tests caging-sim caging-experiment)
gtest_discover_tests(caging_e2e_tests PROPERTIES LABELS e2e DISCOVERY_TIMEOUT 30)

# The recording read by an independent MCAP reader (Node.js, @mcap/core).
add_subdirectory(mcap_reader)
# The paper's figures from a run (deploy/caging-figures).
add_subdirectory(figures)
# Mutated scene files through caging-sim.
add_subdirectory(fuzz)
# The core's folders and what each may include.
add_subdirectory(layering)

if(CAGING_BUILD_BENCHMARKS)
  find_package(benchmark REQUIRED)
  add_executable(caging-bench bench/bench_control_step.cc bench/two_pass_baseline.cc)
  target_link_libraries(caging-bench PRIVATE caging_io benchmark::benchmark)
  target_compile_definitions(caging-bench PRIVATE CAGING_CONFIG_DIR="${PROJECT_SOURCE_DIR}/config")
endif()

# The distributed system: real processes over real Fast DDS, each test on a domain id of its own.
if(CAGING_BUILD_DDS)
  add_executable(caging_integration_tests integration/test_distributed.cc integration/test_faults.cc
    integration/test_pingpong.cc integration/test_replay.cc)
  target_link_libraries(caging_integration_tests PRIVATE caging_dds GTest::gtest_main)
  target_compile_definitions(caging_integration_tests PRIVATE
    CAGING_BIN_DIR="${CMAKE_RUNTIME_OUTPUT_DIRECTORY}"
    CAGING_CONFIG_DIR="${PROJECT_SOURCE_DIR}/config")
  add_dependencies(caging_integration_tests caging-sim caging-experiment caging-launch caging-robot caging-environment
    caging-coordinator caging-monitor caging-fault caging-replay caging-pingpong)
  # The launcher's parts and the realtime recorder's period matching, without DDS traffic.
  add_executable(caging_launch_unit_tests unit/launch/test_mission_clock.cc unit/nodes/test_period_matcher.cc
    unit/launch/test_fault_tracker.cc
    unit/launch/test_tick_rate_watch.cc)
  target_link_libraries(caging_launch_unit_tests PRIVATE caging_launch_parts GTest::gtest_main)
  target_include_directories(caging_launch_unit_tests PRIVATE ${PROJECT_SOURCE_DIR}/services/launch)
  gtest_discover_tests(caging_launch_unit_tests PROPERTIES LABELS unit)
  # The nodes without a process or middleware: each node's behaviour, and whole missions over the in-process
  # transport against caging-sim.
  add_executable(caging_node_tests unit/nodes/test_coordinator_node.cc unit/nodes/test_environment_node.cc
    unit/nodes/test_in_process_mission.cc
    unit/nodes/test_robot_node.cc)
  target_link_libraries(caging_node_tests PRIVATE caging_nodes GTest::gtest_main)
  target_compile_definitions(caging_node_tests PRIVATE
    CAGING_SIM_BINARY="$<TARGET_FILE:caging-sim>"
    CAGING_CONFIG_DIR="${PROJECT_SOURCE_DIR}/config")
  add_dependencies(caging_node_tests caging-sim)
  gtest_discover_tests(caging_node_tests TEST_FILTER "*InProcessMission*" PROPERTIES LABELS e2e)
  gtest_discover_tests(caging_node_tests TEST_FILTER "-*InProcessMission*" PROPERTIES LABELS unit)
  add_executable(caging_node_allocation_tests unit/nodes/test_nodes_no_allocation.cc)
  target_link_libraries(caging_node_allocation_tests PRIVATE caging_nodes GTest::gtest_main)
  target_compile_definitions(caging_node_allocation_tests PRIVATE CAGING_CONFIG_DIR="${PROJECT_SOURCE_DIR}/config")
  gtest_discover_tests(caging_node_allocation_tests PROPERTIES LABELS unit)
  # The team samples' conversions and checks, without DDS traffic.
  add_library(caging_syscall_seen_by_a_library SHARED unit/dds/syscall_seen_by_a_library.cc)
  add_executable(caging_wire_unit_tests unit/dds/test_wire.cc unit/dds/test_thread_id.cc)
  target_link_libraries(caging_wire_unit_tests PRIVATE caging_dds caging_syscall_seen_by_a_library GTest::gtest_main)
  # Those that hold a CPU (a realtime spinner, a pinned busy loop) one at a time: beside another test they would
  # slow it, and what they measure of the scheduler would not be theirs alone.
  set(cpu_holding_tests "BatchWaitShares.*:RunawayLimit.*")
  gtest_discover_tests(caging_wire_unit_tests TEST_FILTER "-${cpu_holding_tests}" PROPERTIES LABELS unit)
  gtest_discover_tests(caging_wire_unit_tests TEST_FILTER "${cpu_holding_tests}" PROPERTIES LABELS unit RUN_SERIAL TRUE)
  # The transport's floor for the distributed benchmark (deploy/bench-distributed.sh).
  add_executable(caging-pingpong bench/pingpong.cc)
  target_link_libraries(caging-pingpong PRIVATE caging_dds)
  # One at a time: they count processes and shared-memory files, which a concurrent test would add to.
  gtest_discover_tests(caging_integration_tests PROPERTIES LABELS integration RUN_SERIAL TRUE TIMEOUT 300
    DISCOVERY_TIMEOUT 30)
endif()
