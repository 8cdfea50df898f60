# run.mcap read by @mcap/core, an MCAP implementation that is not ours. The node packages come from the lock file,
# installed by a test of their own into the build tree (node_modules is never in the source tree).
find_program(CAGING_NODE node REQUIRED)
find_program(CAGING_NPM npm REQUIRED)

set(reader_dir ${CMAKE_CURRENT_BINARY_DIR})
foreach(file package.json package-lock.json check_recording.js sim_check.js)
  configure_file(${file} ${reader_dir}/${file} COPYONLY)
endforeach()

add_test(NAME mcap_reader.npm_ci
  COMMAND ${CAGING_NPM} ci --ignore-scripts --no-audit --no-fund
  WORKING_DIRECTORY ${reader_dir})
set_tests_properties(mcap_reader.npm_ci PROPERTIES FIXTURES_SETUP mcap_reader_packages LABELS e2e TIMEOUT 300)

foreach(mode complete killed)
  add_test(NAME mcap_reader.${mode}_run
    COMMAND ${CAGING_NODE} ${reader_dir}/sim_check.js --sim $<TARGET_FILE:caging-sim>
            --config ${PROJECT_SOURCE_DIR}/config/paper_scene.textproto --out ${reader_dir}/runs/${mode} ${mode})
  set_tests_properties(mcap_reader.${mode}_run PROPERTIES FIXTURES_REQUIRED mcap_reader_packages LABELS e2e
    TIMEOUT 120)
endforeach()
