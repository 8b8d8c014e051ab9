// Exploration data sets as rosbags of modex/Transition messages: written by
// the explorer (or `modex explore` directly), read by the trainer.
#pragma once
#include <string>
#include <vector>

#include "modex/Transition.h"
#include "modex/core/dataset.h"

namespace modex::ros_bridge {

constexpr const char* kTransitionTopic = "/hand/transitions";

modex::Transition toMessage(const TransitionSet& data, size_t row);
// Appends a message to a set; throws modex::Error naming `where` on a mismatch (hand, setting, dims).
void appendMessage(const modex::Transition& msg, TransitionSet* data, const std::string& where);

void writeTransitionBag(const std::string& path, const TransitionSet& data, const std::string& topic = kTransitionTopic);

struct BagReadReport {
  size_t transitions = 0;
  bool recovered = false;  // read by scanning a damaged bag record by record
  std::string note;
};

// Reads one or more bags into one set (episodes kept apart between bags).
// A damaged bag (truncated, unindexed, corrupt) is an error naming it, unless
// `recover`: then its valid prefix is read by scanning its records.
TransitionSet readTransitionBags(const std::vector<std::string>& paths, bool recover = false,
                                 std::vector<BagReadReport>* reports = nullptr);

// The scanner behind `recover`: every complete Transition record in the file, in order.
TransitionSet scanTransitionBag(const std::string& path, BagReadReport* report = nullptr);

}  // namespace modex::ros_bridge
