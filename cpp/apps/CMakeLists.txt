# The native tools: the fusion server, depth capture and the sensor PC's program. In the wheel they
# go to the environment's bin/ (on PATH).
add_executable(mvmocap-server server_main.cpp)
target_link_libraries(mvmocap-server PRIVATE mvmocap_server)
add_executable(mvmocap-capture capture_main.cpp)
target_link_libraries(mvmocap-capture PRIVATE mvmocap_calib)
# mvmocap-sensor loads the Azure Kinect SDKs at run time (sensor/sdk.cpp): building needs none of them.
find_package(Threads REQUIRED)
add_executable(mvmocap-sensor sensor/sensor_main.cpp sensor/options.cpp sensor/camera.cpp sensor/stream.cpp
                              sensor/cloud.cpp sensor/sdk.cpp)
# It needs the C sender alone (no Eigen, OpenSSL or PCL), so that it builds wherever the SDKs run.
target_link_libraries(mvmocap-sensor PRIVATE mvmocap_sender_static Threads::Threads ${CMAKE_DL_LIBS})
target_include_directories(mvmocap-sensor PRIVATE ${MVMOCAP_GENERATED_INCLUDE})
set(MVMOCAP_APPS mvmocap-server mvmocap-capture mvmocap-sensor)
foreach(app ${MVMOCAP_APPS})
  target_compile_options(${app} PRIVATE ${MVMOCAP_WARNINGS})
  # At the top of the build tree (build/cpp/mvmocap-server), where scripts and tests look for them.
  set_target_properties(${app} PROPERTIES RUNTIME_OUTPUT_DIRECTORY ${PROJECT_BINARY_DIR})
endforeach()
if(MVMOCAP_BUILD_PYTHON)
  install(TARGETS ${MVMOCAP_APPS} RUNTIME DESTINATION ${SKBUILD_SCRIPTS_DIR} COMPONENT python)
else()
  install(TARGETS ${MVMOCAP_APPS} RUNTIME DESTINATION ${CMAKE_INSTALL_BINDIR} COMPONENT dev)
endif()
