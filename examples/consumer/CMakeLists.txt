# A separate project that uses an installed mvmocap, the way an application links it.
cmake_minimum_required(VERSION 3.18)
project(mvmocap_consumer LANGUAGES CXX)
find_package(mvmocap 0.1 REQUIRED)
add_executable(fuse_two_sensors main.cpp)
target_link_libraries(fuse_two_sensors PRIVATE mvmocap::mvmocap)
