cmake_minimum_required(VERSION 3.25)
project(caging LANGUAGES CXX VERSION 0.1.0)

set(CMAKE_CXX_STANDARD 17)
set(CMAKE_CXX_STANDARD_REQUIRED ON)
set(CMAKE_CXX_EXTENSIONS OFF)
if(NOT CMAKE_BUILD_TYPE)
  set(CMAKE_BUILD_TYPE Release CACHE STRING "Build type" FORCE)
endif()
set(CMAKE_RUNTIME_OUTPUT_DIRECTORY ${CMAKE_BINARY_DIR}/bin)
add_compile_options(-Wall -Wextra -Wpedantic)

option(CAGING_BUILD_TESTS "Build the tests" ON)
option(CAGING_BUILD_BENCHMARKS "Build the benchmarks" ON)

find_package(Eigen3 3.4 REQUIRED NO_MODULE)
find_package(fcl 0.7 REQUIRED)
find_package(Protobuf 3.21 REQUIRED)

add_subdirectory(idl)
add_subdirectory(common)
add_subdirectory(services)

if(CAGING_BUILD_TESTS)
  enable_testing()
  add_subdirectory(tests)
endif()
