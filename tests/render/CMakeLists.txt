set(CAMRIG_RENDER_TEST_SOURCES exact_renderer_test.cpp speckle_texture_test.cpp streaming_renderer_test.cpp
    scene_config_test.cpp)
if(TARGET camrig_board AND EXISTS ${CMAKE_CURRENT_SOURCE_DIR}/charuco_texture_test.cpp)
  list(APPEND CAMRIG_RENDER_TEST_SOURCES charuco_texture_test.cpp)
endif()
camrig_add_test(render_test SOURCES ${CAMRIG_RENDER_TEST_SOURCES} DEPS camrig_render)
