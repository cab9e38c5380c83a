# An application that only fuses: it links mvmocap::core (Eigen only), nothing of PCL, VTK,
# OpenNI2 or OpenSSL, whether mvmocap was installed shared or static.
cmake_minimum_required(VERSION 3.18)
project(mvmocap_consumer_core LANGUAGES CXX)
find_package(mvmocap 0.1 REQUIRED COMPONENTS core)
add_executable(consumer_core consumer_core.cpp)
target_link_libraries(consumer_core PRIVATE mvmocap::core)
