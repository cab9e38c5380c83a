# libFuzzer targets for everything mvmocap reads from a network or a file (docs/reliability.md).
# Built with clang, AddressSanitizer and UndefinedBehaviorSanitizer, from the core sources that
# do not need PCL or OpenNI2. scripts/fuzz.sh builds and runs them.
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

find_package(Eigen3 3.3 REQUIRED NO_MODULE)
find_package(nlohmann_json 3.9 REQUIRED)
find_package(OpenSSL 3.0 REQUIRED COMPONENTS Crypto)

set(ROOT ${CMAKE_CURRENT_SOURCE_DIR}/..)
set(MODELS ${ROOT}/cpp/models/kinect_v2.json|${ROOT}/cpp/models/azure_kinect.json)
set(EMBEDDED ${CMAKE_CURRENT_BINARY_DIR}/generated/builtin_models.cpp)
add_custom_command(OUTPUT ${EMBEDDED}
  COMMAND ${CMAKE_COMMAND} -DOUT=${EMBEDDED} "-DFILES=${MODELS}" -P ${ROOT}/cmake/EmbedModels.cmake
  DEPENDS ${ROOT}/cpp/models/kinect_v2.json ${ROOT}/cpp/models/azure_kinect.json VERBATIM)

set(SANITIZE -fsanitize=address,undefined -fno-sanitize-recover=undefined -fno-omit-frame-pointer)
add_library(core STATIC
  ${ROOT}/cpp/src/skeleton.cpp ${ROOT}/cpp/src/geometry.cpp ${ROOT}/cpp/src/profile.cpp
  ${ROOT}/cpp/src/confidence.cpp ${ROOT}/cpp/src/fusion.cpp ${ROOT}/cpp/src/protocol.cpp
  ${ROOT}/cpp/src/auth.cpp ${ROOT}/cpp/src/recording.cpp ${ROOT}/cpp/src/rig.cpp
  ${ROOT}/cpp/src/server.cpp ${ROOT}/cpp/src/server_config.cpp ${EMBEDDED})
target_include_directories(core PUBLIC ${ROOT}/cpp/include)
target_compile_options(core PUBLIC ${SANITIZE} -fsanitize=fuzzer-no-link)
target_link_libraries(core PUBLIC Eigen3::Eigen nlohmann_json::nlohmann_json OpenSSL::Crypto)

foreach(target datagram server rig profile model config keys recording)
  add_executable(fuzz_${target} fuzz_${target}.cpp)
  target_link_libraries(fuzz_${target} PRIVATE core)
  target_link_options(fuzz_${target} PRIVATE ${SANITIZE} -fsanitize=fuzzer)
endforeach()
