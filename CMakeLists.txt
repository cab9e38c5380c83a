cmake_minimum_required(VERSION 3.18)
# The version is set here and nowhere else: version.hpp is generated from it, and pyproject.toml
# reads it from this line.
project(mvmocap VERSION 0.1.0 LANGUAGES C CXX)  # C: the embeddable sender

option(BUILD_SHARED_LIBS "Build the mvmocap libraries as shared libraries" ON)
option(MVMOCAP_WITH_PCL "ICP, the floor and point-cloud files (mvmocap::calib) with PCL" ON)
option(MVMOCAP_WITH_OPENNI2 "Depth capture from OpenNI2 devices and .oni files (mvmocap::calib)" ON)
option(MVMOCAP_BUILD_APPS "Build mvmocap-server and mvmocap-capture" ON)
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
find_package(nlohmann_json 3.9 REQUIRED)                # header-only: never a dependency of an install
find_package(OpenSSL 3.0 REQUIRED COMPONENTS Crypto)    # mvmocap::io: HMAC-SHA256 of signed datagrams
if(MVMOCAP_WITH_PCL)
  # Debian's PCLConfig pulls VTK, whose VTK::mpi target needs MPI::MPI_C: C is enabled (above).
  find_package(PCL 1.12 REQUIRED COMPONENTS common kdtree search filters features registration sample_consensus segmentation io)
  find_package(OpenMP REQUIRED COMPONENTS CXX)  # PCL's multithreaded normal estimation
endif()
if(MVMOCAP_WITH_OPENNI2)
  find_package(PkgConfig REQUIRED)
  pkg_check_modules(OpenNI2 REQUIRED IMPORTED_TARGET libopenni2)
endif()

# Generated public headers (the version, what this build has) live beside the others once installed.
set(MVMOCAP_GENERATED_INCLUDE ${PROJECT_BINARY_DIR}/include)
foreach(feature PCL OPENNI2)
  if(MVMOCAP_WITH_${feature})
    set(MVMOCAP_WITH_${feature}_BOOL true)
  else()
    set(MVMOCAP_WITH_${feature}_BOOL false)
  endif()
endforeach()
configure_file(cmake/version.hpp.in ${MVMOCAP_GENERATED_INCLUDE}/mvmocap/version.hpp @ONLY)

set(MVMOCAP_WARNINGS $<$<CXX_COMPILER_ID:GNU,Clang>:-Wall -Wextra -Wpedantic>)
set(MVMOCAP_COMPONENTS core io server calib sender)

# One link target per stage of the data flow: mvmocap_<name> in cpp/src/<name>/, exported as
# mvmocap::<name> in its own export set (so that find_package(mvmocap COMPONENTS core) loads only
# core's targets and, for a static install, looks only for core's dependencies).
function(mvmocap_add_component name)
  add_library(mvmocap_${name} ${ARGN})
  add_library(mvmocap::${name} ALIAS mvmocap_${name})
  target_include_directories(mvmocap_${name}
    PUBLIC $<BUILD_INTERFACE:${PROJECT_SOURCE_DIR}/cpp/include> $<BUILD_INTERFACE:${MVMOCAP_GENERATED_INCLUDE}>
           $<INSTALL_INTERFACE:${CMAKE_INSTALL_INCLUDEDIR}>
    PRIVATE ${PROJECT_SOURCE_DIR}/cpp/src)
  target_compile_options(mvmocap_${name} PRIVATE ${MVMOCAP_WARNINGS})
  set_target_properties(mvmocap_${name} PROPERTIES EXPORT_NAME ${name} VERSION ${PROJECT_VERSION}
                                                   SOVERSION ${PROJECT_VERSION_MAJOR})
  install(TARGETS mvmocap_${name} EXPORT mvmocap_${name}Targets
    LIBRARY DESTINATION ${CMAKE_INSTALL_LIBDIR} COMPONENT dev
    ARCHIVE DESTINATION ${CMAKE_INSTALL_LIBDIR} COMPONENT dev
    RUNTIME DESTINATION ${CMAKE_INSTALL_BINDIR} COMPONENT dev)
  install(EXPORT mvmocap_${name}Targets NAMESPACE mvmocap:: FILE mvmocap_${name}Targets.cmake
    DESTINATION ${CMAKE_INSTALL_LIBDIR}/cmake/mvmocap COMPONENT dev)
endfunction()

foreach(component IN LISTS MVMOCAP_COMPONENTS)
  add_subdirectory(cpp/src/${component})
endforeach()

# Everything at once, as before the split: mvmocap::mvmocap.
add_library(mvmocap INTERFACE)
add_library(mvmocap::mvmocap ALIAS mvmocap)
target_link_libraries(mvmocap INTERFACE mvmocap_core mvmocap_io mvmocap_server mvmocap_calib)
install(TARGETS mvmocap EXPORT mvmocapTargets)
install(EXPORT mvmocapTargets NAMESPACE mvmocap:: FILE mvmocapTargets.cmake
  DESTINATION ${CMAKE_INSTALL_LIBDIR}/cmake/mvmocap COMPONENT dev)

if(MVMOCAP_BUILD_APPS)
  add_subdirectory(cpp/apps)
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
    bindings/calibration.cpp
    bindings/server.cpp)
  target_link_libraries(_core PRIVATE mvmocap)
  install(TARGETS _core LIBRARY DESTINATION mvmocap COMPONENT python)
endif()

if(MVMOCAP_BUILD_TESTS)
  enable_testing()
  add_subdirectory(tests/cpp)
endif()

if(MVMOCAP_BUILD_BENCH)
  add_executable(mvmocap-bench-fusion bench/fusion_bench.cpp)
  target_link_libraries(mvmocap-bench-fusion PRIVATE mvmocap_core)
  # The temporal stage against grouping: internal classes of the server, from its sources' headers.
  add_executable(mvmocap-bench-temporal bench/temporal_bench.cpp)
  target_include_directories(mvmocap-bench-temporal PRIVATE cpp/src)
  target_link_libraries(mvmocap-bench-temporal PRIVATE mvmocap_server)
  add_executable(mvmocap-latency-probe bench/latency_probe.cpp)
  target_link_libraries(mvmocap-latency-probe PRIVATE mvmocap_io)
endif()

# C++ users: headers and an exported CMake package, find_package(mvmocap [COMPONENTS ...]).
install(DIRECTORY cpp/include/mvmocap ${MVMOCAP_GENERATED_INCLUDE}/mvmocap DESTINATION ${CMAKE_INSTALL_INCLUDEDIR}
        COMPONENT dev)
get_target_property(MVMOCAP_LIBRARY_TYPE mvmocap_core TYPE)
configure_package_config_file(cmake/mvmocapConfig.cmake.in
  ${CMAKE_CURRENT_BINARY_DIR}/mvmocapConfig.cmake
  INSTALL_DESTINATION ${CMAKE_INSTALL_LIBDIR}/cmake/mvmocap)
write_basic_package_version_file(${CMAKE_CURRENT_BINARY_DIR}/mvmocapConfigVersion.cmake
  COMPATIBILITY SameMinorVersion)
install(FILES ${CMAKE_CURRENT_BINARY_DIR}/mvmocapConfig.cmake ${CMAKE_CURRENT_BINARY_DIR}/mvmocapConfigVersion.cmake
  DESTINATION ${CMAKE_INSTALL_LIBDIR}/cmake/mvmocap COMPONENT dev)
