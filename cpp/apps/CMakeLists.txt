# The native tools: the fusion server and depth capture. In the wheel they go to the environment's
# bin/ (on PATH).
add_executable(mvmocap-server server_main.cpp)
target_link_libraries(mvmocap-server PRIVATE mvmocap_server)
add_executable(mvmocap-capture capture_main.cpp)
target_link_libraries(mvmocap-capture PRIVATE mvmocap_calib)
foreach(app mvmocap-server mvmocap-capture)
  target_compile_options(${app} PRIVATE ${MVMOCAP_WARNINGS})
  # At the top of the build tree (build/cpp/mvmocap-server), where scripts and tests look for them.
  set_target_properties(${app} PROPERTIES RUNTIME_OUTPUT_DIRECTORY ${PROJECT_BINARY_DIR})
endforeach()
if(MVMOCAP_BUILD_PYTHON)
  install(TARGETS mvmocap-server mvmocap-capture RUNTIME DESTINATION ${SKBUILD_SCRIPTS_DIR} COMPONENT python)
else()
  install(TARGETS mvmocap-server mvmocap-capture RUNTIME DESTINATION ${CMAKE_INSTALL_BINDIR} COMPONENT dev)
endif()
