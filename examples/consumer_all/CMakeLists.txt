# An application that uses every component: fusion (core), the wire format and rigs (io), the
# server's engine (server), and calibration and point clouds (calib).
cmake_minimum_required(VERSION 3.18)
project(mvmocap_consumer_all LANGUAGES CXX)
find_package(mvmocap 0.1 REQUIRED COMPONENTS core io server calib)
add_executable(consumer_all consumer_all.cpp)
target_link_libraries(consumer_all PRIVATE mvmocap::mvmocap)
