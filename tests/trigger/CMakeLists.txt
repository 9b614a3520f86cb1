if(NOT TARGET camrig_trigger)
  return()
endif()
camrig_add_test(trigger_test
  SOURCES rig_config_test.cpp pulse_train_test.cpp verify_test.cpp
  DEPS camrig_trigger opencv_core opencv_imgcodecs)
