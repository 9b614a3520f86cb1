# camrig_camera: the Camera interface, its factory and backends.
if(NOT EXISTS ${CMAKE_CURRENT_SOURCE_DIR}/camera.cpp OR NOT TARGET camrig_render)
  return()  # folder still being written
endif()
set(CAMRIG_CAMERA_SOURCES camera.cpp synthetic_camera.cpp)
set(CAMRIG_CAMERA_DEFINES "")
set(CAMRIG_CAMERA_PRIVATE_DEPS "")

# --- libcamera backend (section owned by the hardware work) ---
if(TARGET PkgConfig::LIBCAMERA AND EXISTS ${CMAKE_CURRENT_SOURCE_DIR}/libcamera_camera.cpp)
  list(APPEND CAMRIG_CAMERA_SOURCES libcamera_camera.cpp)
  list(APPEND CAMRIG_CAMERA_DEFINES CAMRIG_WITH_LIBCAMERA=1)
  list(APPEND CAMRIG_CAMERA_PRIVATE_DEPS PkgConfig::LIBCAMERA)
endif()
# --- V4L2 backend ---
if(EXISTS ${CMAKE_CURRENT_SOURCE_DIR}/v4l2_camera.cpp)
  list(APPEND CAMRIG_CAMERA_SOURCES v4l2_camera.cpp)
  list(APPEND CAMRIG_CAMERA_DEFINES CAMRIG_WITH_V4L2=1)
endif()
# --- end of backend sections ---

camrig_add_library(camrig_camera
  SOURCES ${CAMRIG_CAMERA_SOURCES}
  PUBLIC_DEPS camrig_common camrig_render ${OpenCV_LIBS}
  PRIVATE_DEPS ${CAMRIG_CAMERA_PRIVATE_DEPS})
target_compile_definitions(camrig_camera PRIVATE ${CAMRIG_CAMERA_DEFINES})
