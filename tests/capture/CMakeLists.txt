camrig_add_test(capture_core_test
  SOURCES name_template_test.cpp frame_selector_test.cpp frame_writer_test.cpp frame_sink_test.cpp
  DEPS camrig_capture_core)
