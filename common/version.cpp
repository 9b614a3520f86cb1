#include "common/version.h"

#include "camrig_version_info.h"  // generated in the build tree

namespace camrig {

const std::string& VersionString() {
  static const std::string version =
      std::string(CAMRIG_PROJECT_VERSION) + (std::string(CAMRIG_GIT_DESCRIPTION).empty()
                                                 ? std::string()
                                                 : std::string(" (git ") + CAMRIG_GIT_DESCRIPTION + ")");
  return version;
}

const std::string& ProjectVersion() {
  static const std::string version = CAMRIG_PROJECT_VERSION;
  return version;
}

}  // namespace camrig
