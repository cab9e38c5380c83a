# mvmocap::io: what crosses a wire or a disk: the datagram protocol, recordings, rig files, keys and
# the datagrams' HMAC-SHA256 (OpenSSL's libcrypto, private).
mvmocap_add_component(io protocol.cpp auth.cpp recording.cpp rig.cpp)
target_link_libraries(mvmocap_io PUBLIC mvmocap_core PRIVATE $<BUILD_INTERFACE:nlohmann_json::nlohmann_json> OpenSSL::Crypto)
