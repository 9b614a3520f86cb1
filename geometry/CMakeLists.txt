camrig_add_library(camrig_geometry
  SOURCES camera_model.cpp
  PUBLIC_DEPS Eigen3::Eigen)
