// Gesture cost functions as text: the Python (TorchScript subset) an LLM
// writes, in the paper's style:
//
//   def gesture_ok_allegro(fingertip_position):   # [N, fingers, 3] -> [N]
//       loss1 = torch.norm(fingertip_position[:,0] - fingertip_position[:,3], dim=-1)
//       ...
//       return loss
//
// This file is the gatekeeper, with no torch in it: it finds the function in
// an LLM's reply, checks the source before anything compiles it (an
// allow-list of names, tensor operations and loop forms, so no file, network
// or process access and no loop without a small literal bound), and rewrites
// the one form libtorch 1.13's TorchScript rejects, `torch.norm(x, dim=-1)`.
#pragma once
#include <string>
#include <vector>

namespace modex::gesture {

// The text of the first function in an LLM reply: inside a ``` fence when
// there is one, from the first line starting with `def` to the end of its
// block (helper functions right after it are kept). Throws modex::Error when
// the reply holds no function.
std::string extractFunction(const std::string& reply);

struct CheckedSource {
  std::string function_name;   // the entry point: gesture_<name>_<hand>
  std::string parameter_name;  // its one argument (fingertip_position in the paper)
  std::string original;        // as given
  std::string compilable;      // with torch.norm(x, dim=..) rewritten so that TorchScript accepts it
};

struct SourceRules {
  std::string hand;               // when set, the function name must end in _<hand>
  std::size_t max_bytes = 16384;
  int max_loops = 2;              // `for` statements and comprehensions
  int max_loop_bound = 32;        // largest literal in range(...)
};

// Checks and rewrites a cost function. Throws modex::Error naming the line
// and what is not allowed: no function, a wrong name or signature, a banned
// keyword (import, while, lambda, ...), a name or operation outside the
// allow-list, a loop without a small bound.
CheckedSource checkCostSource(const std::string& source, const SourceRules& rules = {});

// The allow-lists, for the docs and the prompt.
const std::vector<std::string>& allowedTorchFunctions();
const std::vector<std::string>& allowedTensorMethods();

}  // namespace modex::gesture
