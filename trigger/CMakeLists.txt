# camrig_trigger: rig config, pulse scheduling, session verification, node control client, demo;
# the `camrig` master CLI is a thin main.cpp over it.
if(NOT TARGET camrig_gpio OR NOT TARGET camrig_capture_core)
  return()  # the output line comes from gpio/, session-name rules and image encoders from capture/
endif()
camrig_add_library(camrig_trigger
  SOURCES rig_config.cpp pulse_train.cpp fire.cpp stop_signal.cpp verify.cpp sync_check.cpp sync_train.cpp spin_waiter.cpp node_client.cpp local_rig.cpp demo.cpp
          cli_trigger.cpp cli_verify.cpp cli_nodes.cpp cli_demo.cpp
  PUBLIC_DEPS camrig_common camrig_gpio camrig_capture_core nlohmann_json::nlohmann_json CLI11::CLI11
  PRIVATE_DEPS opencv_core opencv_imgcodecs PkgConfig::HTTPLIB Threads::Threads)
camrig_add_executable(camrig SOURCES main.cpp DEPS camrig_trigger)
