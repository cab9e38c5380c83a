# An application with a tracker of its own, linking the embeddable sender from an install of mvmocap:
#   cmake -S examples/sender_c -B build-sender -DCMAKE_PREFIX_PATH=<prefix> && cmake --build build-sender
cmake_minimum_required(VERSION 3.18)
project(send_body LANGUAGES C)
find_package(mvmocap 0.1 REQUIRED COMPONENTS sender)  # nothing else: no Eigen, no OpenSSL
add_executable(send_body send_body.c)
set_target_properties(send_body PROPERTIES C_STANDARD 99 C_STANDARD_REQUIRED ON)
target_link_libraries(send_body PRIVATE mvmocap::sender)
