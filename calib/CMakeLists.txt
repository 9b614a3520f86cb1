# camrig_calib: ChArUco detection, intrinsics, pose, pixel->mm mapping, merge; camrig-calib binary.
# (Source list globbed while the folder is being written; made explicit before release.)
file(GLOB CAMRIG_CALIB_SOURCES CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/*.cpp)
list(REMOVE_ITEM CAMRIG_CALIB_SOURCES ${CMAKE_CURRENT_SOURCE_DIR}/main.cpp)
if(CAMRIG_CALIB_SOURCES)
  camrig_add_library(camrig_calib
    SOURCES ${CAMRIG_CALIB_SOURCES}
    PUBLIC_DEPS camrig_common camrig_geometry camrig_board ${OpenCV_LIBS} Ceres::ceres CLI11::CLI11)
  if(TARGET PkgConfig::MATIO)
    target_link_libraries(camrig_calib PRIVATE PkgConfig::MATIO)
    target_compile_definitions(camrig_calib PRIVATE CAMRIG_WITH_MATIO=1)
  endif()
  if(EXISTS ${CMAKE_CURRENT_SOURCE_DIR}/main.cpp)
    camrig_add_executable(camrig-calib SOURCES main.cpp DEPS camrig_calib)
    install(TARGETS camrig-calib RUNTIME DESTINATION ${CMAKE_INSTALL_BINDIR} COMPONENT calib)
  endif()
endif()
