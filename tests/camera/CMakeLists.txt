# --- hardware backends (libcamera, V4L2): tests of their error paths run everywhere; streaming tests
# skip with the reason where no camera / vivid device exists.
if(TARGET camrig_camera)
  if(TARGET PkgConfig::LIBCAMERA AND EXISTS ${PROJECT_SOURCE_DIR}/camera/libcamera_camera.cpp)
    camrig_add_test(libcamera_camera_test SOURCES libcamera_camera_test.cpp DEPS camrig_camera LABELS hardware)
  endif()
  if(EXISTS ${PROJECT_SOURCE_DIR}/camera/v4l2_camera.cpp)
    camrig_add_test(v4l2_camera_test SOURCES v4l2_camera_test.cpp DEPS camrig_camera LABELS hardware)
  endif()
endif()
# --- end of hardware backends ---
