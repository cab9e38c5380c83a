# mvmocap::sender: the embeddable sender (mvmocap/sender.h) for applications with a tracker of their
# own. C99 and nothing but the C library and the system's sockets (ws2_32 on Windows): shared
# (mvmocap::sender) and static (mvmocap::sender_static), whatever BUILD_SHARED_LIBS says.
mvmocap_add_component(sender SHARED sender.c digest.c key_file.c)
add_library(mvmocap_sender_static STATIC sender.c digest.c key_file.c)
add_library(mvmocap::sender_static ALIAS mvmocap_sender_static)
target_include_directories(mvmocap_sender_static
  PUBLIC $<BUILD_INTERFACE:${PROJECT_SOURCE_DIR}/cpp/include> $<INSTALL_INTERFACE:${CMAKE_INSTALL_INCLUDEDIR}>)
target_compile_options(mvmocap_sender_static PRIVATE ${MVMOCAP_WARNINGS})
set_target_properties(mvmocap_sender_static PROPERTIES EXPORT_NAME sender_static)
target_compile_definitions(mvmocap_sender PRIVATE MVMOCAP_SENDER_BUILDING INTERFACE MVMOCAP_SENDER_SHARED)
foreach(target mvmocap_sender mvmocap_sender_static)
  set_target_properties(${target} PROPERTIES C_STANDARD 99 C_STANDARD_REQUIRED ON C_EXTENSIONS OFF
                                             C_VISIBILITY_PRESET hidden)
  if(WIN32)
    target_link_libraries(${target} PRIVATE ws2_32)
  elseif(UNIX)
    target_link_libraries(${target} PRIVATE m)
  endif()
endforeach()
install(TARGETS mvmocap_sender_static EXPORT mvmocap_senderTargets
  ARCHIVE DESTINATION ${CMAKE_INSTALL_LIBDIR} COMPONENT dev)
