// SHA-256 of a file's bytes (OpenSSL's libcrypto): duplicate images are refused by it, and the provenance
// block of camera.yaml / pose.yaml records it, so a result names exactly the images it came from.
#pragma once

#include <string>
#include <string_view>

#include "common/status.h"

namespace camrig::calib {

std::string Sha256Hex(std::string_view bytes);

// The whole file read into memory (images are small enough) and its hash.
Expected<std::string> ReadFileBytes(const std::string& path);

}  // namespace camrig::calib
