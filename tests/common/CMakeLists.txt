camrig_add_test(common_test SOURCES yaml_reader_test.cpp atomic_file_test.cpp log_test.cpp DEPS camrig_common)
