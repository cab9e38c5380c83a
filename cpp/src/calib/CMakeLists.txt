# mvmocap::calib: calibration (skeleton-based initial guess, ICP refinement, the floor), point
# clouds and depth capture. PCL and OpenNI2 are used only here, in the files named for them, and
# each can be left out (MVMOCAP_WITH_PCL, MVMOCAP_WITH_OPENNI2): its functions then say so.
mvmocap_add_component(calib skeleton_calibration.cpp depth.cpp pose_graph.cpp)
target_link_libraries(mvmocap_calib PUBLIC mvmocap_core)
if(MVMOCAP_WITH_PCL)
  target_sources(mvmocap_calib PRIVATE icp.cpp pointcloud.cpp)
  target_link_libraries(mvmocap_calib PRIVATE ${PCL_LIBRARIES} OpenMP::OpenMP_CXX)
  target_include_directories(mvmocap_calib SYSTEM PRIVATE ${PCL_INCLUDE_DIRS})
  target_compile_definitions(mvmocap_calib PRIVATE ${PCL_DEFINITIONS})
  # GCC 12 misreads Eigen's SSE loads inlined from PCL's templates (-Warray-bounds false positives).
  set_source_files_properties(icp.cpp PROPERTIES COMPILE_OPTIONS "$<$<CXX_COMPILER_ID:GNU>:-Wno-array-bounds>")
else()
  target_sources(mvmocap_calib PRIVATE without_pcl.cpp)
endif()
if(MVMOCAP_WITH_OPENNI2)
  target_sources(mvmocap_calib PRIVATE openni_capture.cpp)
  target_link_libraries(mvmocap_calib PRIVATE PkgConfig::OpenNI2)
else()
  target_sources(mvmocap_calib PRIVATE without_openni2.cpp)
endif()
