// The rig page (trigger/rig_page.html), built into camrig-master at configure time.
#pragma once

#include <string>

namespace camrig {

const std::string& RigPageHtml();

}  // namespace camrig
