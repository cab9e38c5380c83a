# mvmocap::server: the engine (admission, clock offsets, grouping, association and tracking, fusion
# and output: a file each, no sockets) and the UDP server, a thin transport around it.
mvmocap_add_component(server
  admission.cpp sensor_models.cpp grouping.cpp instants.cpp association.cpp fusion_output.cpp profile_learner.cpp engine.cpp
  server_options.cpp server_config.cpp server.cpp)
target_link_libraries(mvmocap_server PUBLIC mvmocap_core mvmocap_io PRIVATE $<BUILD_INTERFACE:nlohmann_json::nlohmann_json>)
