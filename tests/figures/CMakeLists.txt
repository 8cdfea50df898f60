# deploy/caging-figures on a real run: the PNGs exist and are real pictures; bad input is refused.
# Debian's python3, which python3-matplotlib installs into (a python3 found first on PATH may lack it).
find_program(CAGING_DEBIAN_PYTHON3 python3 PATHS /usr/bin NO_DEFAULT_PATH REQUIRED)
add_test(NAME figures.from_a_run
  COMMAND ${CAGING_DEBIAN_PYTHON3} ${CMAKE_CURRENT_SOURCE_DIR}/test_figures.py
          ${PROJECT_SOURCE_DIR}/deploy/caging-figures $<TARGET_FILE:caging-sim>
          ${PROJECT_SOURCE_DIR}/config/paper_scene.textproto ${CMAKE_CURRENT_BINARY_DIR}/work
          $<TARGET_FILE:caging-experiment>)
set_tests_properties(figures.from_a_run PROPERTIES LABELS e2e TIMEOUT 300)
