// The paper's few-shot prompt (appendix, "Prompt of gesture generation"),
// built for any hand from its conventions and two exemplars of its library.
#pragma once
#include <string>
#include <vector>

#include "modex/gesture/conventions.h"
#include "modex/gesture/library.h"

namespace modex::gesture {

struct Prompt {
  std::string system;
  std::string user;
};

// The paper's system prompt verbatim around the exemplars, followed by the
// hand's conventions and the rules a reply must follow (one function named
// gesture_<name>_<hand>, torch operations only). Throws when there are no exemplars.
Prompt buildPrompt(const GestureConventions& conventions, const std::vector<const LibraryGesture*>& exemplars,
                   const std::string& request);

}  // namespace modex::gesture
