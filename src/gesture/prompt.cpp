#include "modex/gesture/prompt.h"

#include "modex/core/error.h"

namespace modex::gesture {

Prompt buildPrompt(const GestureConventions& c, const std::vector<const LibraryGesture*>& exemplars,
                   const std::string& request) {
  if (exemplars.empty()) throw Error("the gesture library of '" + c.hand + "' has no exemplars for the prompt");
  if (request.find_first_not_of(" \t\n") == std::string::npos) throw Error("the gesture request is empty");
  Prompt p;
  // the paper's words (appendix, "Prompt of gesture generation"), then the examples
  p.system = "You are acquired to generate code to control a robotic hand to make gestures, here are some examples:\n\n";
  for (const auto* e : exemplars) p.system += e->source + (e->source.back() == '\n' ? "" : "\n") + "\n";
  p.system += "Refer to the examples and generate gestures according to the users' request.\n";
  // what the paper's docstrings say only in part: this hand's conventions and the reply's form
  p.system += "\nThe hand is the " + c.hand + ". fingertip_position is a tensor of shape num_envs x finger_num x 3, "
              "in metres, in the " + c.frame + ".\nindices: " + c.indices + "\nstraight: " + c.straight +
              "\ncurled: " + c.curled +
              "\nReply with one Python function named gesture_<name>_" + c.hand +
              "(fingertip_position) that returns one cost per env (lower is better), using torch tensor "
              "operations only: no imports, no while loops, no printing, no files.\n";
  p.user = request;
  return p;
}

}  // namespace modex::gesture
