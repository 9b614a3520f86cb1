# camrig_calib: ChArUco detection, intrinsics, pose, pixel->mm mapping, merge; and the camrig-calib binary.
camrig_add_library(camrig_calib
  SOURCES
    charuco_detection.cpp camera_yaml.cpp covariance.cpp intrinsics.cpp report.cpp board_print.cpp
    pose.cpp pose_yaml.cpp refraction.cpp similarity.cpp transform.cpp field_io.cpp merge.cpp
    cli_intrinsics.cpp cli_mapping.cpp
  PUBLIC_DEPS camrig_common camrig_geometry camrig_board ${OpenCV_LIBS} Ceres::ceres CLI11::CLI11)
if(TARGET PkgConfig::MATIO)
  target_link_libraries(camrig_calib PRIVATE PkgConfig::MATIO)
  target_compile_definitions(camrig_calib PRIVATE CAMRIG_WITH_MATIO=1)
endif()

camrig_add_executable(camrig-calib SOURCES main.cpp DEPS camrig_calib)
