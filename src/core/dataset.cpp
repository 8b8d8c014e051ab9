#include "modex/core/dataset.h"

#include <algorithm>
#include <cmath>
#include <map>
#include <numeric>
#include <random>
#include <set>

#include "modex/core/error.h"

namespace modex {

void TransitionSet::reserve(size_t n) {
  states.reserve(n * state_dim);
  actions.reserve(n * action_dim);
  next_states.reserve(n * state_dim);
  episodes.reserve(n);
  steps.reserve(n);
}

void TransitionSet::add(std::int32_t episode, std::int32_t step, const float* s, const float* a, const float* s2) {
  states.insert(states.end(), s, s + state_dim);
  actions.insert(actions.end(), a, a + action_dim);
  next_states.insert(next_states.end(), s2, s2 + state_dim);
  episodes.push_back(episode);
  steps.push_back(step);
}

void TransitionSet::append(const TransitionSet& o, const std::string& what) {
  if (size() == 0 && hand.empty()) {
    *this = o;
    return;
  }
  if (o.hand != hand) throw Error(what + " is for hand '" + o.hand + "', not '" + hand + "'");
  if (o.setting != setting) {
    throw Error(what + " is " + settingName(o.setting) + " data; cannot mix it with " + settingName(setting) + " data");
  }
  if (o.state_dim != state_dim || o.action_dim != action_dim) {
    throw Error(what + " has dims state " + std::to_string(o.state_dim) + " / action " + std::to_string(o.action_dim) +
                ", expected " + std::to_string(state_dim) + " / " + std::to_string(action_dim));
  }
  // keep episodes distinct: shift the other set's episode numbers past ours
  const std::int32_t offset = episodes.empty() ? 0 : *std::max_element(episodes.begin(), episodes.end()) + 1;
  states.insert(states.end(), o.states.begin(), o.states.end());
  actions.insert(actions.end(), o.actions.begin(), o.actions.end());
  next_states.insert(next_states.end(), o.next_states.begin(), o.next_states.end());
  for (auto e : o.episodes) episodes.push_back(e + offset);
  steps.insert(steps.end(), o.steps.begin(), o.steps.end());
}

void TransitionSet::validate(const std::string& what) const {
  if (size() == 0) throw Error(what + " is empty: no transitions");
  if (state_dim <= 0 || action_dim <= 0) throw Error(what + " has no dims");
  const size_t n = size();
  if (states.size() != n * state_dim || next_states.size() != n * state_dim || actions.size() != n * action_dim ||
      steps.size() != n) {
    throw Error(what + ": inconsistent sizes");
  }
  auto check = [&](const std::vector<float>& v, int dim, const char* field) {
    for (size_t i = 0; i < v.size(); ++i) {
      if (!std::isfinite(v[i])) {
        throw Error(what + ": " + field + " of transition " + std::to_string(i / dim) + " (episode " +
                    std::to_string(episodes[i / dim]) + ", step " + std::to_string(steps[i / dim]) +
                    ") is not finite");
      }
    }
  };
  check(states, state_dim, "state");
  check(actions, action_dim, "action");
  check(next_states, state_dim, "next_state");
}

void TransitionSet::truncate(size_t n) {
  n = std::min(n, size());
  states.resize(n * state_dim);
  actions.resize(n * action_dim);
  next_states.resize(n * state_dim);
  episodes.resize(n);
  steps.resize(n);
}

void sortByEpisodeStep(TransitionSet* d) {
  std::vector<size_t> order(d->size());
  std::iota(order.begin(), order.end(), 0);
  std::stable_sort(order.begin(), order.end(), [&](size_t a, size_t b) {
    return d->episodes[a] != d->episodes[b] ? d->episodes[a] < d->episodes[b] : d->steps[a] < d->steps[b];
  });
  if (std::is_sorted(order.begin(), order.end())) return;
  TransitionSet out;
  out.hand = d->hand;
  out.setting = d->setting;
  out.state_dim = d->state_dim;
  out.action_dim = d->action_dim;
  out.reserve(d->size());
  for (size_t i : order) {
    out.add(d->episodes[i], d->steps[i], &d->states[i * d->state_dim], &d->actions[i * d->action_dim],
            &d->next_states[i * d->state_dim]);
  }
  *d = std::move(out);
}

std::vector<size_t> windowStarts(const TransitionSet& d, int horizon) {
  std::vector<size_t> starts;
  if (horizon < 1) return starts;
  // rows i .. i+horizon-1 must be one episode's consecutive steps (a dropped message breaks a window)
  for (size_t i = 0; i + horizon <= d.size(); ++i) {
    const size_t last = i + horizon - 1;
    if (d.episodes[last] == d.episodes[i] && d.steps[last] - d.steps[i] == horizon - 1) starts.push_back(i);
  }
  return starts;
}

namespace {
// The distinct episode ids, ascending.
std::vector<std::int32_t> episodeIds(const TransitionSet& d) {
  std::vector<std::int32_t> ids(d.episodes.begin(), d.episodes.end());
  std::sort(ids.begin(), ids.end());
  ids.erase(std::unique(ids.begin(), ids.end()), ids.end());
  return ids;
}

std::uint64_t splitmix64(std::uint64_t x) {
  x += 0x9E3779B97F4A7C15ULL;
  x = (x ^ (x >> 30)) * 0xBF58476D1CE4E5B9ULL;
  x = (x ^ (x >> 27)) * 0x94D049BB133111EBULL;
  return x ^ (x >> 31);
}

// Rows of the episodes in `held` to `held_out`, the others to `train`.
void splitByHeld(const TransitionSet& d, const std::set<std::int32_t>& held, TransitionSet* train,
                 TransitionSet* held_out) {
  for (TransitionSet* out : {train, held_out}) {
    *out = TransitionSet();
    out->hand = d.hand;
    out->setting = d.setting;
    out->state_dim = d.state_dim;
    out->action_dim = d.action_dim;
  }
  for (size_t i = 0; i < d.size(); ++i) {
    TransitionSet* out = held.count(d.episodes[i]) ? held_out : train;
    out->add(d.episodes[i], d.steps[i], &d.states[i * d.state_dim], &d.actions[i * d.action_dim],
             &d.next_states[i * d.state_dim]);
  }
}
}  // namespace

void splitByEpisode(const TransitionSet& d, double fraction, std::uint64_t seed, TransitionSet* train,
                    TransitionSet* held_out) {
  std::vector<std::int32_t> ids = episodeIds(d);
  std::mt19937_64 rng(seed);
  std::shuffle(ids.begin(), ids.end(), rng);
  size_t n_held = static_cast<size_t>(std::lround(fraction * ids.size()));
  if (fraction > 0 && n_held == 0 && ids.size() > 1) n_held = 1;
  const std::set<std::int32_t> held(ids.begin(), ids.begin() + std::min(n_held, ids.size()));
  splitByHeld(d, held, train, held_out);
}

void splitByEpisodeStable(const TransitionSet& d, double fraction, std::uint64_t seed, TransitionSet* train,
                          TransitionSet* held_out) {
  const std::vector<std::int32_t> ids = episodeIds(d);
  // a uniform number in [0, 1) per episode, from its id and the seed alone
  const std::uint64_t salt = splitmix64(seed);
  auto unit = [salt](std::int32_t id) {
    return static_cast<double>(splitmix64(static_cast<std::uint64_t>(static_cast<std::uint32_t>(id)) ^ salt) >> 11) *
           0x1.0p-53;
  };
  std::set<std::int32_t> held;
  for (auto id : ids)
    if (unit(id) < fraction) held.insert(id);
  if (ids.size() > 1 && fraction > 0) {  // never an empty side: the lowest / highest number moves over
    auto by_unit = [&](std::int32_t a, std::int32_t b) { return unit(a) < unit(b); };
    if (held.empty()) held.insert(*std::min_element(ids.begin(), ids.end(), by_unit));
    if (held.size() == ids.size()) held.erase(*std::max_element(ids.begin(), ids.end(), by_unit));
  }
  splitByHeld(d, held, train, held_out);
}

}  // namespace modex
