# The render server: Beast listener, HTTP and WebSocket sessions, the stream scheduler and the
# protocol. Boost.Beast stays inside this library; nothing below it includes a network header.
file(GLOB NET_SOURCES CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/*.cpp)
find_package(Boost 1.81 REQUIRED)
# Movie jobs' frames.zip (Debian's libzip).
pkg_check_modules(LIBZIP REQUIRED IMPORTED_TARGET libzip)

# proto/ (schemas and the OpenAPI document) is compiled in, so the server validates against
# exactly the files the clients are tested with, wherever the binary runs.
set(PROTO_EMBED ${CMAKE_CURRENT_BINARY_DIR}/proto_embed.cpp)
gridleap_embed_proto(${PROTO_EMBED})

add_library(gridleap_net STATIC ${NET_SOURCES} ${PROTO_EMBED})
target_include_directories(gridleap_net PUBLIC ${GRIDLEAP_ROOT}/server)
# Public: a TU that includes Asio without it (the tests' client) would otherwise instantiate
# the same Asio templates differently, an ODR violation that -O0 turned into a garbage socket.
target_compile_definitions(gridleap_net PRIVATE GRIDLEAP_WEB_ROOT="${GRIDLEAP_ROOT}/client/web"
  PUBLIC BOOST_ASIO_NO_DEPRECATED)
target_link_libraries(gridleap_net
  PUBLIC gridleap_batch gridleap_render gridleap_image gridleap_store gridleap_core
  PRIVATE Boost::headers Threads::Threads PkgConfig::LIBZIP)
gridleap_light_optimise(gridleap_net)
