# The core's folders include only the folders before them, and the core no middleware (check_layers.py).
find_program(CAGING_LAYERS_PYTHON3 python3 REQUIRED)
add_test(NAME layering.core_folders_use_only_those_before_them
  COMMAND ${CAGING_LAYERS_PYTHON3} ${CMAKE_CURRENT_SOURCE_DIR}/check_layers.py ${PROJECT_SOURCE_DIR}/common)
set_tests_properties(layering.core_folders_use_only_those_before_them PROPERTIES LABELS unit TIMEOUT 30)
