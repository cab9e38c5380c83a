# mvmocap::server: the fusion server (sensor streams in, fused frames out) and its settings.
mvmocap_add_component(server server.cpp server_config.cpp)
target_link_libraries(mvmocap_server PUBLIC mvmocap_core mvmocap_io PRIVATE $<BUILD_INTERFACE:nlohmann_json::nlohmann_json>)
