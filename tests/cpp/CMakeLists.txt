find_package(GTest REQUIRED)
include(GoogleTest)

foreach(area skeleton geometry profile confidence fusion protocol recording server calibration)
  add_executable(test_${area} test_${area}.cpp)
  target_link_libraries(test_${area} PRIVATE mvmocap GTest::gtest_main)
  gtest_discover_tests(test_${area} DISCOVERY_TIMEOUT 30)
endforeach()
# The batch kernels once more on the baseline instruction set (where AVX2 is there, it is the default).
foreach(area confidence fusion)
  gtest_discover_tests(test_${area} TEST_SUFFIX .baseline_simd PROPERTIES ENVIRONMENT MVMOCAP_SIMD=baseline
                       DISCOVERY_TIMEOUT 30)
endforeach()
target_compile_definitions(test_skeleton PRIVATE MVMOCAP_SOURCE_DIR="${PROJECT_SOURCE_DIR}")
target_compile_definitions(test_calibration PRIVATE MVMOCAP_SOURCE_DIR="${PROJECT_SOURCE_DIR}")

# The consumer example: configure, build and run it against an install of this build.
add_test(NAME consumer_install
  COMMAND ${CMAKE_COMMAND} --install ${PROJECT_BINARY_DIR} --prefix ${CMAKE_CURRENT_BINARY_DIR}/consumer-prefix)
add_test(NAME consumer_configure
  COMMAND ${CMAKE_COMMAND} -S ${PROJECT_SOURCE_DIR}/examples/consumer -B ${CMAKE_CURRENT_BINARY_DIR}/consumer-build
          -DCMAKE_PREFIX_PATH=${CMAKE_CURRENT_BINARY_DIR}/consumer-prefix -DCMAKE_BUILD_TYPE=Release
          # A sanitized library needs a sanitized program (the runtime comes first).
          "-DCMAKE_CXX_FLAGS=$<$<BOOL:${MVMOCAP_SANITIZE}>:-fsanitize=address,undefined>"
          "-DCMAKE_EXE_LINKER_FLAGS=$<$<BOOL:${MVMOCAP_SANITIZE}>:-fsanitize=address,undefined>")
add_test(NAME consumer_build COMMAND ${CMAKE_COMMAND} --build ${CMAKE_CURRENT_BINARY_DIR}/consumer-build)
add_test(NAME consumer_run COMMAND ${CMAKE_CURRENT_BINARY_DIR}/consumer-build/fuse_two_sensors)
set_tests_properties(consumer_configure PROPERTIES DEPENDS consumer_install)
set_tests_properties(consumer_build PROPERTIES DEPENDS consumer_configure)
set_tests_properties(consumer_run PROPERTIES DEPENDS consumer_build PASS_REGULAR_EXPRESSION "fused 25 joints")
set_tests_properties(consumer_install consumer_configure consumer_build consumer_run PROPERTIES RESOURCE_LOCK consumer)
