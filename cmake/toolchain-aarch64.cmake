# Cross-compiling camrig for 64-bit Raspberry Pi OS / Debian arm64 on a Debian amd64 machine, with
# Debian multiarch (see docs/lab.md, "Building for the Pis"):
#   dpkg --add-architecture arm64 && apt-get update
#   apt-get install crossbuild-essential-arm64 <the :arm64 -dev packages>
#   cmake -S . -B build-arm64 -G Ninja -DCMAKE_TOOLCHAIN_FILE=cmake/toolchain-aarch64.cmake
# Tests are built only when qemu-user can run them (gtest_discover_tests runs each test binary at
# build time); otherwise configure with -DCAMRIG_BUILD_TESTS=OFF.
set(CMAKE_SYSTEM_NAME Linux)
set(CMAKE_SYSTEM_PROCESSOR aarch64)
set(CAMRIG_CROSS_TRIPLET aarch64-linux-gnu)

set(CMAKE_C_COMPILER ${CAMRIG_CROSS_TRIPLET}-gcc)
set(CMAKE_CXX_COMPILER ${CAMRIG_CROSS_TRIPLET}-g++)
# Multiarch: arm64 libraries live in /usr/lib/aarch64-linux-gnu, headers are shared in /usr/include.
set(CMAKE_LIBRARY_ARCHITECTURE ${CAMRIG_CROSS_TRIPLET})
set(CMAKE_FIND_ROOT_PATH_MODE_PROGRAM NEVER)

# pkg-config must see only the arm64 .pc files.
set(ENV{PKG_CONFIG_LIBDIR} "/usr/lib/${CAMRIG_CROSS_TRIPLET}/pkgconfig:/usr/share/pkgconfig")
set(ENV{PKG_CONFIG_PATH} "")

find_program(CAMRIG_QEMU_AARCH64 NAMES qemu-aarch64-static qemu-aarch64)
if(CAMRIG_QEMU_AARCH64)
  set(CMAKE_CROSSCOMPILING_EMULATOR ${CAMRIG_QEMU_AARCH64} -L /usr/${CAMRIG_CROSS_TRIPLET})
endif()

# The .deb packages name the target architecture.
set(CPACK_DEBIAN_PACKAGE_ARCHITECTURE arm64)
