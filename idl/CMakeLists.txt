# Protobuf schemas, compiled into the build tree (nothing generated is committed).
add_library(caging_proto STATIC)
protobuf_generate(TARGET caging_proto LANGUAGE cpp
  PROTOS ${CMAKE_CURRENT_SOURCE_DIR}/caging/config.proto
  IMPORT_DIRS ${CMAKE_CURRENT_SOURCE_DIR}
  PROTOC_OUT_DIR ${CMAKE_CURRENT_BINARY_DIR})
target_include_directories(caging_proto PUBLIC ${CMAKE_CURRENT_BINARY_DIR})
target_link_libraries(caging_proto PUBLIC protobuf::libprotobuf)
set_target_properties(caging_proto PROPERTIES POSITION_INDEPENDENT_CODE ON)
# Generated code is not ours to warn about.
target_compile_options(caging_proto PRIVATE -w)
