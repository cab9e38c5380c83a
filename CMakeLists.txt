cmake_minimum_required(VERSION 3.18)
# C is enabled on purpose: Debian's PCLConfig pulls VTK, whose VTK::mpi target needs MPI::MPI_C.
project(mvmocap VERSION 0.1.0 LANGUAGES C CXX)

option(BUILD_SHARED_LIBS "Build libmvmocap as a shared library" ON)
option(MVMOCAP_BUILD_PYTHON "Build the Python module (scikit-build-core turns this on)" OFF)
option(MVMOCAP_BUILD_TESTS "Build the C++ unit tests" OFF)
option(MVMOCAP_BUILD_BENCH "Build the native benchmarks" OFF)
option(MVMOCAP_SANITIZE "Build everything with AddressSanitizer and UndefinedBehaviorSanitizer (scripts/sanitize.sh)" OFF)

set(CMAKE_CXX_STANDARD 17)
set(CMAKE_CXX_STANDARD_REQUIRED ON)
set(CMAKE_CXX_EXTENSIONS OFF)
set(CMAKE_POSITION_INDEPENDENT_CODE ON)
if(NOT CMAKE_BUILD_TYPE AND NOT CMAKE_CONFIGURATION_TYPES)
  set(CMAKE_BUILD_TYPE Release CACHE STRING "Build type" FORCE)
endif()

if(MVMOCAP_SANITIZE)
  # Any undefined behaviour aborts (a test then fails) instead of printing and going on.
  add_compile_options(-fsanitize=address,undefined -fno-sanitize-recover=undefined -fno-omit-frame-pointer)
  add_link_options(-fsanitize=address,undefined)
endif()

include(GNUInstallDirs)
include(CMakePackageConfigHelpers)

find_package(Eigen3 3.3 REQUIRED NO_MODULE)
find_package(nlohmann_json 3.9 REQUIRED)
find_package(OpenSSL 3.0 REQUIRED COMPONENTS Crypto)  # HMAC-SHA256 of signed datagrams
# PCL (ICP calibration) and OpenNI2 (depth capture) are found here so that the whole
# dependency set is checked at configure time; only calibration and capture sources use them.
find_package(PCL 1.12 REQUIRED COMPONENTS common kdtree search filters features registration sample_consensus segmentation io)
find_package(OpenMP REQUIRED COMPONENTS CXX)  # PCL's multithreaded normal estimation
find_package(PkgConfig REQUIRED)
pkg_check_modules(OpenNI2 REQUIRED IMPORTED_TARGET libopenni2)

# Built-in skeleton models are data (JSON files), compiled into the library.
set(MVMOCAP_MODEL_FILES
  ${CMAKE_CURRENT_SOURCE_DIR}/cpp/models/kinect_v2.json
  ${CMAKE_CURRENT_SOURCE_DIR}/cpp/models/azure_kinect.json)
set(MVMOCAP_EMBEDDED_MODELS ${CMAKE_CURRENT_BINARY_DIR}/generated/builtin_models.cpp)
string(REPLACE ";" "|" MVMOCAP_MODEL_FILES_ARG "${MVMOCAP_MODEL_FILES}")
add_custom_command(
  OUTPUT ${MVMOCAP_EMBEDDED_MODELS}
  COMMAND ${CMAKE_COMMAND} -DOUT=${MVMOCAP_EMBEDDED_MODELS} "-DFILES=${MVMOCAP_MODEL_FILES_ARG}"
          -P ${CMAKE_CURRENT_SOURCE_DIR}/cmake/EmbedModels.cmake
  VERBATIM
  DEPENDS ${MVMOCAP_MODEL_FILES} ${CMAKE_CURRENT_SOURCE_DIR}/cmake/EmbedModels.cmake
  COMMENT "Embedding built-in skeleton models")

add_library(mvmocap
  cpp/src/skeleton.cpp
  cpp/src/geometry.cpp
  cpp/src/profile.cpp
  cpp/src/confidence.cpp
  cpp/src/fusion.cpp
  cpp/src/protocol.cpp
  cpp/src/auth.cpp
  cpp/src/recording.cpp
  cpp/src/rig.cpp
  cpp/src/server.cpp
  cpp/src/server_config.cpp
  cpp/src/calibration.cpp
  cpp/src/pointcloud.cpp
  cpp/src/capture.cpp
  ${MVMOCAP_EMBEDDED_MODELS})
add_library(mvmocap::mvmocap ALIAS mvmocap)
target_include_directories(mvmocap PUBLIC
  $<BUILD_INTERFACE:${CMAKE_CURRENT_SOURCE_DIR}/cpp/include>
  $<INSTALL_INTERFACE:${CMAKE_INSTALL_INCLUDEDIR}>)
target_link_libraries(mvmocap PUBLIC Eigen3::Eigen PRIVATE nlohmann_json::nlohmann_json OpenSSL::Crypto ${PCL_LIBRARIES} OpenMP::OpenMP_CXX
  PkgConfig::OpenNI2)
target_include_directories(mvmocap SYSTEM PRIVATE ${PCL_INCLUDE_DIRS})
target_compile_definitions(mvmocap PRIVATE ${PCL_DEFINITIONS})
# -fno-math-errno -fno-trapping-math: sqrt compiles to one instruction and branch-free loops
# vectorise (nothing here reads errno or floating-point exception flags); -fopenmp-simd: the
# reductions marked "omp simd" may be reordered (no OpenMP runtime).
target_compile_options(mvmocap PRIVATE $<$<CXX_COMPILER_ID:GNU,Clang>:-Wall -Wextra -Wpedantic -fno-math-errno -fno-trapping-math -fopenmp-simd>)
# The batch confidence kernels once more for AVX2 (4 skeletons per vector), used where the CPU has
# it; the rest of the library stays at the baseline instruction set.
include(CheckCXXCompilerFlag)
check_cxx_compiler_flag(-mavx2 MVMOCAP_COMPILER_HAS_AVX2)
if(MVMOCAP_COMPILER_HAS_AVX2 AND CMAKE_SYSTEM_PROCESSOR MATCHES "^(x86_64|AMD64|amd64)$")
  target_sources(mvmocap PRIVATE cpp/src/confidence_avx2.cpp)
  set_source_files_properties(cpp/src/confidence_avx2.cpp PROPERTIES COMPILE_OPTIONS -mavx2)
  set_source_files_properties(cpp/src/confidence.cpp PROPERTIES COMPILE_DEFINITIONS MVMOCAP_HAVE_AVX2)
endif()
# GCC 12 misreads Eigen's SSE loads inlined from PCL's templates (-Warray-bounds false positives).
set_source_files_properties(cpp/src/calibration.cpp PROPERTIES COMPILE_OPTIONS "$<$<CXX_COMPILER_ID:GNU>:-Wno-array-bounds>")
set_target_properties(mvmocap PROPERTIES VERSION ${PROJECT_VERSION} SOVERSION ${PROJECT_VERSION_MAJOR})

# The native tools: the fusion server and depth capture. In the wheel they go to the
# environment's bin/ (on PATH).
add_executable(mvmocap-server cpp/apps/server_main.cpp)
target_link_libraries(mvmocap-server PRIVATE mvmocap nlohmann_json::nlohmann_json)
target_compile_options(mvmocap-server PRIVATE $<$<CXX_COMPILER_ID:GNU,Clang>:-Wall -Wextra -Wpedantic>)
add_executable(mvmocap-capture cpp/apps/capture_main.cpp)
target_link_libraries(mvmocap-capture PRIVATE mvmocap)
target_compile_options(mvmocap-capture PRIVATE $<$<CXX_COMPILER_ID:GNU,Clang>:-Wall -Wextra -Wpedantic>)
if(MVMOCAP_BUILD_PYTHON)
  install(TARGETS mvmocap-server mvmocap-capture RUNTIME DESTINATION ${SKBUILD_SCRIPTS_DIR} COMPONENT python)
else()
  install(TARGETS mvmocap-server mvmocap-capture RUNTIME DESTINATION ${CMAKE_INSTALL_BINDIR} COMPONENT dev)
endif()

if(MVMOCAP_BUILD_PYTHON)
  find_package(Python 3.9 REQUIRED COMPONENTS Interpreter Development.Module)
  find_package(pybind11 2.13 CONFIG REQUIRED)
  pybind11_add_module(_core
    bindings/module.cpp
    bindings/skeleton.cpp
    bindings/geometry.cpp
    bindings/profile.cpp
    bindings/fusion.cpp
    bindings/protocol.cpp
    bindings/calibration.cpp)
  target_link_libraries(_core PRIVATE mvmocap)
  install(TARGETS _core LIBRARY DESTINATION mvmocap COMPONENT python)
endif()

if(MVMOCAP_BUILD_TESTS)
  enable_testing()
  add_subdirectory(tests/cpp)
endif()

if(MVMOCAP_BUILD_BENCH)
  add_executable(mvmocap-bench-fusion bench/fusion_bench.cpp)
  target_link_libraries(mvmocap-bench-fusion PRIVATE mvmocap)
  add_executable(mvmocap-latency-probe bench/latency_probe.cpp)
  target_link_libraries(mvmocap-latency-probe PRIVATE mvmocap)
endif()

# C++ users: headers, library and an exported CMake package (find_package(mvmocap)).
install(TARGETS mvmocap EXPORT mvmocapTargets
  LIBRARY DESTINATION ${CMAKE_INSTALL_LIBDIR} COMPONENT dev
  ARCHIVE DESTINATION ${CMAKE_INSTALL_LIBDIR} COMPONENT dev
  RUNTIME DESTINATION ${CMAKE_INSTALL_BINDIR} COMPONENT dev)
install(DIRECTORY cpp/include/mvmocap DESTINATION ${CMAKE_INSTALL_INCLUDEDIR} COMPONENT dev)
install(EXPORT mvmocapTargets NAMESPACE mvmocap:: FILE mvmocapTargets.cmake
  DESTINATION ${CMAKE_INSTALL_LIBDIR}/cmake/mvmocap COMPONENT dev)
configure_package_config_file(cmake/mvmocapConfig.cmake.in
  ${CMAKE_CURRENT_BINARY_DIR}/mvmocapConfig.cmake
  INSTALL_DESTINATION ${CMAKE_INSTALL_LIBDIR}/cmake/mvmocap)
write_basic_package_version_file(${CMAKE_CURRENT_BINARY_DIR}/mvmocapConfigVersion.cmake
  COMPATIBILITY SameMinorVersion)
install(FILES ${CMAKE_CURRENT_BINARY_DIR}/mvmocapConfig.cmake ${CMAKE_CURRENT_BINARY_DIR}/mvmocapConfigVersion.cmake
  DESTINATION ${CMAKE_INSTALL_LIBDIR}/cmake/mvmocap COMPONENT dev)
