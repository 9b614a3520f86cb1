# OpenCV (libpng, libtiff) is the reference reader here; the library itself does not use it.
find_package(TIFF REQUIRED)
camrig_add_test(codec_test
  SOURCES png_encoder_test.cpp tiff_encoder_test.cpp task_pool_test.cpp
  DEPS camrig_codec ${OpenCV_LIBS} TIFF::TIFF
  LABELS codec)
