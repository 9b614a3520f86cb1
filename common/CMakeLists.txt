camrig_add_library(camrig_common
  SOURCES status.cpp clock.cpp yaml_reader.cpp atomic_file.cpp service_notify.cpp log.cpp version.cpp
  PUBLIC_DEPS yaml-cpp::yaml-cpp spdlog::spdlog nlohmann_json::nlohmann_json Threads::Threads)
if(TARGET PkgConfig::SYSTEMD)
  target_link_libraries(camrig_common PRIVATE PkgConfig::SYSTEMD)
  target_compile_definitions(camrig_common PRIVATE CAMRIG_HAVE_SYSTEMD=1)
endif()

# common/version.h: the version header, rewritten at every build when `git describe` changed.
set(CAMRIG_VERSION_INFO ${CMAKE_CURRENT_BINARY_DIR}/generated/camrig_version_info.h)
add_custom_target(camrig_version_info
  COMMAND ${CMAKE_COMMAND} -DSOURCE_DIR=${PROJECT_SOURCE_DIR} -DOUT=${CAMRIG_VERSION_INFO}
          -DPROJECT_VERSION=${PROJECT_VERSION} -P ${PROJECT_SOURCE_DIR}/cmake/CamrigVersionFile.cmake
  BYPRODUCTS ${CAMRIG_VERSION_INFO}
  COMMENT "camrig version header"
  VERBATIM)
add_dependencies(camrig_common camrig_version_info)
target_include_directories(camrig_common PRIVATE ${CMAKE_CURRENT_BINARY_DIR}/generated)
