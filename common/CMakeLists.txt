camrig_add_library(camrig_common
  SOURCES status.cpp clock.cpp yaml_reader.cpp atomic_file.cpp service_notify.cpp log.cpp
  PUBLIC_DEPS yaml-cpp::yaml-cpp spdlog::spdlog nlohmann_json::nlohmann_json Threads::Threads)
if(TARGET PkgConfig::SYSTEMD)
  target_link_libraries(camrig_common PRIVATE PkgConfig::SYSTEMD)
  target_compile_definitions(camrig_common PRIVATE CAMRIG_HAVE_SYSTEMD=1)
endif()
