# camrig_render: synthetic images of a textured plane with known truth (exact and streaming renderers,
# speckle and ChArUco textures, displacement fields, the `synthetic:` scene config).
set(CAMRIG_RENDER_SOURCES displacement_field.cpp speckle_texture.cpp exact_renderer.cpp streaming_renderer.cpp)
set(CAMRIG_RENDER_DEPS camrig_common camrig_geometry Eigen3::Eigen ${OpenCV_LIBS})
if(TARGET camrig_board)
  list(APPEND CAMRIG_RENDER_SOURCES charuco_texture.cpp)
  list(APPEND CAMRIG_RENDER_DEPS camrig_board)
endif()
if(EXISTS ${CMAKE_CURRENT_SOURCE_DIR}/scene_config.cpp)
  list(APPEND CAMRIG_RENDER_SOURCES scene_config.cpp)
endif()
camrig_add_library(camrig_render
  SOURCES ${CAMRIG_RENDER_SOURCES}
  PUBLIC_DEPS ${CAMRIG_RENDER_DEPS})
if(TARGET camrig_board)
  # Users of scene_config.h / charuco_texture.h see whether the ChArUco scene is built in.
  target_compile_definitions(camrig_render PUBLIC CAMRIG_WITH_BOARD=1)
endif()
