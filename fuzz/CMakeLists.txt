# libFuzzer targets for everything mvmocap reads from a network or a file (docs/reliability.md),
# built with clang, AddressSanitizer and UndefinedBehaviorSanitizer against the project's own
# components, configured without PCL and OpenNI2 (which none of them reads with). scripts/fuzz.sh
# builds and runs them.
cmake_minimum_required(VERSION 3.18)
project(mvmocap_fuzz LANGUAGES CXX)
if(NOT CMAKE_CXX_COMPILER_ID STREQUAL "Clang")
  message(FATAL_ERROR "libFuzzer needs clang: configure with -DCMAKE_CXX_COMPILER=clang++")
endif()
set(CMAKE_CXX_STANDARD 17)
set(CMAKE_CXX_STANDARD_REQUIRED ON)
if(NOT CMAKE_BUILD_TYPE)
  set(CMAKE_BUILD_TYPE RelWithDebInfo)
endif()

set(SANITIZE -fsanitize=address,undefined -fno-sanitize-recover=undefined -fno-omit-frame-pointer)
add_compile_options(${SANITIZE} -fsanitize=fuzzer-no-link)
set(BUILD_SHARED_LIBS OFF)
set(MVMOCAP_WITH_PCL OFF)
set(MVMOCAP_WITH_OPENNI2 OFF)
set(MVMOCAP_BUILD_APPS OFF)
add_subdirectory(.. mvmocap EXCLUDE_FROM_ALL)

find_package(nlohmann_json 3.9 REQUIRED)
foreach(target datagram server rig profile model config keys recording)
  add_executable(fuzz_${target} fuzz_${target}.cpp)
  target_link_libraries(fuzz_${target} PRIVATE mvmocap::core mvmocap::io mvmocap::server nlohmann_json::nlohmann_json)
  target_link_options(fuzz_${target} PRIVATE ${SANITIZE} -fsanitize=fuzzer)
endforeach()
