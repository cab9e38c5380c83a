find_package(GTest REQUIRED)
include(GoogleTest)

# Each area's tests link only the component that holds it: a missing dependency between the
# components shows here as a link error.
set(component_of_skeleton core)
set(component_of_geometry core)
set(component_of_profile core)
set(component_of_confidence core)
set(component_of_fusion core)
set(component_of_protocol io)
set(component_of_recording io)
set(component_of_server server)
set(component_of_calibration calib)
foreach(area skeleton geometry profile confidence fusion protocol recording server calibration)
  add_executable(test_${area} test_${area}.cpp)
  target_link_libraries(test_${area} PRIVATE mvmocap::${component_of_${area}} GTest::gtest_main)
  # One label each (a list does not survive gtest_discover_tests): ctest -L unit runs them all
  # (the label is a regex), -L unit-core one component's.
  gtest_discover_tests(test_${area} DISCOVERY_TIMEOUT 30 PROPERTIES LABELS unit-${component_of_${area}})
endforeach()
# The batch kernels once more on the baseline instruction set (where AVX2 is there, it is the default).
foreach(area confidence fusion)
  gtest_discover_tests(test_${area} TEST_SUFFIX .baseline_simd
                       PROPERTIES ENVIRONMENT MVMOCAP_SIMD=baseline LABELS unit-core DISCOVERY_TIMEOUT 30)
endforeach()
# The embeddable sender, in C: its digests against published vectors, its encoder's checks (static,
# so that the private digest functions link).
add_executable(test_sender test_sender.c)
target_link_libraries(test_sender PRIVATE mvmocap::sender_static)
target_include_directories(test_sender PRIVATE ${PROJECT_SOURCE_DIR}/cpp/src)
# The clock estimator is header-only and private: the server tests reach it directly.
target_include_directories(test_server PRIVATE ${PROJECT_SOURCE_DIR}/cpp/src)
set_target_properties(test_sender PROPERTIES C_STANDARD 99 C_STANDARD_REQUIRED ON C_EXTENSIONS OFF)
add_test(NAME sender COMMAND test_sender)
set_tests_properties(sender PROPERTIES LABELS unit-sender PASS_REGULAR_EXPRESSION "every check passed")
target_compile_definitions(test_skeleton PRIVATE MVMOCAP_SOURCE_DIR="${PROJECT_SOURCE_DIR}")
target_compile_definitions(test_calibration PRIVATE MVMOCAP_SOURCE_DIR="${PROJECT_SOURCE_DIR}")

# The consumer examples, built against an install of this build the way an application would be
# (shared or static, as this build is): examples/consumer_core links mvmocap::core alone and must
# not depend on PCL, VTK, OpenNI2 or OpenSSL; examples/consumer_all uses every component.
set(prefix ${CMAKE_CURRENT_BINARY_DIR}/consumer-prefix)
add_test(NAME consumer_install COMMAND ${CMAKE_COMMAND} --install ${PROJECT_BINARY_DIR} --prefix ${prefix} --component dev)
set_tests_properties(consumer_install PROPERTIES LABELS consumer RESOURCE_LOCK consumer FIXTURES_SETUP consumer_prefix)
foreach(consumer core all)
  set(build ${CMAKE_CURRENT_BINARY_DIR}/consumer-${consumer})
  add_test(NAME consumer_${consumer}_configure
    COMMAND ${CMAKE_COMMAND} -S ${PROJECT_SOURCE_DIR}/examples/consumer_${consumer} -B ${build} -G ${CMAKE_GENERATOR}
            -DCMAKE_PREFIX_PATH=${prefix} -DCMAKE_BUILD_TYPE=Release
            # A sanitized library needs a sanitized program (the runtime comes first).
            "-DCMAKE_CXX_FLAGS=$<$<BOOL:${MVMOCAP_SANITIZE}>:-fsanitize=address,undefined>"
            "-DCMAKE_EXE_LINKER_FLAGS=$<$<BOOL:${MVMOCAP_SANITIZE}>:-fsanitize=address,undefined>")
  add_test(NAME consumer_${consumer}_build COMMAND ${CMAKE_COMMAND} --build ${build})
  add_test(NAME consumer_${consumer}_run COMMAND ${build}/consumer_${consumer})
  set_tests_properties(consumer_${consumer}_configure PROPERTIES FIXTURES_REQUIRED consumer_prefix
                       FIXTURES_SETUP consumer_${consumer}_configured)
  set_tests_properties(consumer_${consumer}_build PROPERTIES FIXTURES_REQUIRED consumer_${consumer}_configured
                       FIXTURES_SETUP consumer_${consumer}_built)
  set_tests_properties(consumer_${consumer}_run PROPERTIES FIXTURES_REQUIRED consumer_${consumer}_built)
  set_tests_properties(consumer_${consumer}_configure consumer_${consumer}_build consumer_${consumer}_run
                       PROPERTIES LABELS consumer RESOURCE_LOCK consumer)
endforeach()
# The embeddable sender's example, against the same install: find_package(mvmocap COMPONENTS
# sender) alone, then three frames to the discard port (UDP: sent whether anyone listens or not).
set(build ${CMAKE_CURRENT_BINARY_DIR}/consumer-sender)
add_test(NAME consumer_sender_configure
  COMMAND ${CMAKE_COMMAND} -S ${PROJECT_SOURCE_DIR}/examples/sender_c -B ${build} -G ${CMAKE_GENERATOR}
          -DCMAKE_PREFIX_PATH=${prefix} -DCMAKE_BUILD_TYPE=Release
          "-DCMAKE_C_FLAGS=$<$<BOOL:${MVMOCAP_SANITIZE}>:-fsanitize=address,undefined>"
          "-DCMAKE_EXE_LINKER_FLAGS=$<$<BOOL:${MVMOCAP_SANITIZE}>:-fsanitize=address,undefined>")
add_test(NAME consumer_sender_build COMMAND ${CMAKE_COMMAND} --build ${build})
add_test(NAME consumer_sender_run COMMAND ${build}/send_body 127.0.0.1 9 1 3)
set_tests_properties(consumer_sender_configure PROPERTIES FIXTURES_REQUIRED consumer_prefix
                     FIXTURES_SETUP consumer_sender_configured)
set_tests_properties(consumer_sender_build PROPERTIES FIXTURES_REQUIRED consumer_sender_configured
                     FIXTURES_SETUP consumer_sender_built)
set_tests_properties(consumer_sender_run PROPERTIES FIXTURES_REQUIRED consumer_sender_built
                     PASS_REGULAR_EXPRESSION "sent 3 frames of sensor 1 to 127.0.0.1:9")
set_tests_properties(consumer_sender_configure consumer_sender_build consumer_sender_run
                     PROPERTIES LABELS consumer RESOURCE_LOCK consumer)
# What it loads: the sender and the C library, no C++ runtime, OpenSSL or other mvmocap library
# (not under the sanitizers, whose runtimes bring the C++ one).
if(NOT MVMOCAP_SANITIZE)
  add_test(NAME consumer_sender_dependencies COMMAND ldd ${build}/send_body)
  set_tests_properties(consumer_sender_dependencies PROPERTIES FIXTURES_REQUIRED consumer_sender_built
    LABELS consumer RESOURCE_LOCK consumer
    PASS_REGULAR_EXPRESSION "libmvmocap_sender\\.so.*libc\\.so|libc\\.so.*libmvmocap_sender\\.so"
    FAIL_REGULAR_EXPRESSION "libstdc\\+\\+|libssl|libcrypto|libmvmocap_(core|io|server|calib)")
endif()
set_tests_properties(consumer_core_run PROPERTIES PASS_REGULAR_EXPRESSION "fused 25 joints \\(25 tracked\\)")
set_tests_properties(consumer_all_run PROPERTIES PASS_REGULAR_EXPRESSION "every component: ok")
# What the core-only application loads: no PCL, VTK, OpenNI2 or OpenSSL (libc must be listed, so
# an empty answer cannot pass).
add_test(NAME consumer_core_dependencies COMMAND ldd ${CMAKE_CURRENT_BINARY_DIR}/consumer-core/consumer_core)
set_tests_properties(consumer_core_dependencies PROPERTIES FIXTURES_REQUIRED consumer_core_built
  LABELS consumer RESOURCE_LOCK consumer
  PASS_REGULAR_EXPRESSION "libc\\.so" FAIL_REGULAR_EXPRESSION "libpcl|libvtk|libOpenNI2|libssl|libcrypto|libflann|libboost")
