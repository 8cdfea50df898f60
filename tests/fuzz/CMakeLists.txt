# caging-sim on a few hundred seeded mutations of the paper scene: every run ends in time with an exit code that
# means what it says and valid outputs (scene_fuzz.py).
find_program(CAGING_FUZZ_PYTHON3 python3 REQUIRED)
add_test(NAME fuzz.mutated_scenes
  COMMAND ${CAGING_FUZZ_PYTHON3} ${CMAKE_CURRENT_SOURCE_DIR}/scene_fuzz.py $<TARGET_FILE:caging-sim>
          ${PROJECT_SOURCE_DIR}/config/paper_scene.textproto ${CMAKE_CURRENT_BINARY_DIR}/work 300 30)
set_tests_properties(fuzz.mutated_scenes PROPERTIES LABELS e2e TIMEOUT 120)
