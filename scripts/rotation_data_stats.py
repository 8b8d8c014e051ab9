#!/usr/bin/env python3
"""How far the XHAND rotation data turn the object (docs/real_inhand.md).

For each bag pattern: the |yaw change| of the tracked object over one step and over the
planner's 7 steps, and each episode's net turn, from the 16-d rotation transitions
(12 joints, u, v, cos yaw, sin yaw) the rehearsal writes (explore_NNNN.bag, online_NNNN.bag).
  /usr/bin/python3 scripts/rotation_data_stats.py "RUN/explore_0*.bag" ["RUN/online_0*.bag" ...]
Needs the workspace sourced (rosbag and modex/Transition).
"""
import collections
import glob
import math
import sys

import numpy as np
import rosbag

HORIZON = 7  # the rotation planner's horizon


def yaw(state):
    return math.atan2(state[15], state[14])


def stats(pattern):
    episodes = collections.defaultdict(list)
    files = sorted(glob.glob(pattern))
    for f in files:
        with rosbag.Bag(f) as bag:
            for _, m, _ in bag.read_messages():
                if len(m.state) != 16:
                    raise SystemExit(f"{f}: a {len(m.state)}-d state, not the rotation's 16")
                episodes[(f, m.episode)].append((m.step, yaw(m.state), yaw(m.next_state)))
    one, window, net = [], [], []
    for steps in episodes.values():
        steps.sort()
        turn = np.cumsum([math.remainder(y1 - y0, 2 * math.pi) for _, y0, y1 in steps])
        one += list(np.abs(np.diff(np.concatenate([[0.0], turn]))))
        if len(turn) > HORIZON:
            window += list(np.abs(turn[HORIZON:] - turn[:-HORIZON]))
        net.append(abs(turn[-1]))
    if not one:
        raise SystemExit(f"{pattern}: no transitions")
    one, window, net = (np.degrees(x) for x in (one, window, net))
    print(f"{pattern}: {len(files)} bags, {len(one)} pairs, {len(episodes)} episodes")
    print(f"  |yaw change| over 1 step:  p50 {np.median(one):.2f}  p90 {np.percentile(one, 90):.2f} deg")
    print(f"  |yaw change| over {HORIZON} steps: p50 {np.median(window):.2f}  p90 {np.percentile(window, 90):.2f}  "
          f"p99 {np.percentile(window, 99):.2f} deg")
    print(f"  |net turn| of an episode:  p50 {np.median(net):.2f}  p90 {np.percentile(net, 90):.2f}  max {net.max():.2f} deg")


if __name__ == "__main__":
    if len(sys.argv) < 2:
        raise SystemExit(__doc__)
    for p in sys.argv[1:]:
        stats(p)
