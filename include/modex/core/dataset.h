// Exploration data: transitions (state, action, next state) tagged with their
// episode and step, as recorded by an explorer or read from a bag. Plain
// row-major float storage, ready to hand to the learner without copies.
#pragma once
#include <cstdint>
#include <string>
#include <vector>

#include "modex/core/hand_description.h"

namespace modex {

struct TransitionSet {
  std::string hand;
  Setting setting = Setting::kSequential;
  int state_dim = 0;
  int action_dim = 0;
  std::vector<float> states, actions, next_states;  // N x state_dim, N x action_dim, N x state_dim
  std::vector<std::int32_t> episodes, steps;

  size_t size() const { return episodes.size(); }
  void reserve(size_t n);
  void add(std::int32_t episode, std::int32_t step, const float* state, const float* action, const float* next_state);
  // Appends another set of the same hand, setting and dims; throws modex::Error naming the mismatch.
  void append(const TransitionSet& other, const std::string& what_other = "the other data set");
  // Throws modex::Error on empty data, wrong sizes or a non-finite value (naming its row and field).
  void validate(const std::string& what = "data set") const;
  // Keeps rows [0, n) (n <= size()).
  void truncate(size_t n);
};

// Orders rows by (episode, step), as windows need.
void sortByEpisodeStep(TransitionSet* data);

// For data sorted by episode and step: the first row of every window of
// `horizon` consecutive steps that stays inside one episode.
std::vector<size_t> windowStarts(const TransitionSet& data, int horizon);

// Splits by episode (never cutting an episode in two): about `fraction` of the
// episodes go to the second set. Deterministic for a seed.
void splitByEpisode(const TransitionSet& data, double fraction, std::uint64_t seed, TransitionSet* train,
                    TransitionSet* held_out);

// The same, but each episode's side depends only on its id and the seed (a hash), so
// an episode held out stays held out as the data grow: for learners that retrain on
// appended data (the in-hand loop), whose warm-started nets would otherwise have
// trained on most of the next call's held-out episodes. About `fraction` of the
// episodes are held out; at least one on each side when there are two or more.
void splitByEpisodeStable(const TransitionSet& data, double fraction, std::uint64_t seed, TransitionSet* train,
                          TransitionSet* held_out);

}  // namespace modex
