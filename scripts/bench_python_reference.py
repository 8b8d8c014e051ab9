#!/usr/bin/env python3
"""The planner and the trainer written the plain PyTorch way, as the authors' Python code
would run them, to race the C++ path (`modex bench plan --compare-python`, `modex bench
train --compare-python`). Debian's python3-torch (apt install python3-torch); random weights
of the same shapes, so the arithmetic is the same as the C++ benchmark's.

  bench_python_reference.py plan  --state 15 --action 39 --hidden 256,256,256,256 \
      --samples 600 --horizon 3 --iterations 3 --elites 20 --threads 1 --repeats 15
  bench_python_reference.py train --state 15 --action 39 --hidden 256,256,256,256 \
      --horizon 10 --batch 64 --steps 200 --threads 1

Prints one line: `python plan ms_per_step=...` or `python train windows_per_s=...`.
"""
import argparse
import statistics
import time

import torch


def mlp(inputs, hidden, outputs):
    layers, width = [], inputs
    for h in hidden:
        layers += [torch.nn.Linear(width, h), torch.nn.ReLU()]
        width = h
    layers.append(torch.nn.Linear(width, outputs))
    return torch.nn.Sequential(*layers)


def plan_step(net, state, target, a, n, horizon, iterations, elites, beta, gamma=0.99):
    """One MPC step of CEM through the forward model: sample, roll out, keep the elites."""
    mean = torch.zeros(horizon, a)
    var = torch.ones(horizon, a)
    for _ in range(iterations):
        actions = (mean + var.sqrt() * torch.randn(n, horizon, a)).clamp(-1, 1)
        s = state.expand(n, -1)
        cost = torch.zeros(n)
        for t in range(horizon):
            s = s + net(torch.cat([s, actions[:, t]], 1))  # the model predicts the change
            cost += gamma ** t * (s - target).norm(dim=1)
        idx = cost.topk(elites, largest=False).indices
        e = actions[idx]
        mean = beta * mean + (1 - beta) * e.mean(0)
        var = beta * var + (1 - beta) * e.var(0)
    return mean[0]


def bench_plan(o):
    hidden = [int(x) for x in o.hidden.split(",")]
    net = mlp(o.state + o.action, hidden, o.state).eval()
    times = []
    with torch.no_grad():
        for r in range(o.repeats + 2):
            state = torch.rand(1, o.state) * 0.04 + 0.03
            target = torch.rand(1, o.state) * 0.04 + 0.03
            t0 = time.perf_counter()
            plan_step(net, state, target, o.action, o.samples, o.horizon, o.iterations, o.elites, o.beta)
            if r >= 2:  # two warm-up plans, as the C++ benchmark
                times.append(1000 * (time.perf_counter() - t0))
    print("python plan ms_per_step=%.2f threads=%d torch=%s" % (statistics.median(times), torch.get_num_threads(),
                                                              torch.__version__))


def bench_train(o):
    """The multi-step discounted loss over windows of `horizon` steps, Adam, batch `batch`."""
    hidden = [int(x) for x in o.hidden.split(",")]
    net = mlp(o.state + o.action, hidden, o.state)
    opt = torch.optim.Adam(net.parameters(), lr=1e-4)
    s0 = torch.randn(o.batch, o.state)
    acts = torch.rand(o.batch, o.horizon, o.action) * 2 - 1
    targets = torch.randn(o.batch, o.horizon, o.state)
    weights = torch.tensor([0.95 ** t for t in range(o.horizon)])
    t0 = None
    for step in range(o.steps + 10):
        if step == 10:
            t0 = time.perf_counter()  # after a warm-up
        s = s0
        loss = 0
        for t in range(o.horizon):
            s = s + net(torch.cat([s, acts[:, t]], 1))
            loss = loss + weights[t] * ((s - targets[:, t]) ** 2).mean()
        loss = loss / weights.sum()
        opt.zero_grad()
        loss.backward()
        opt.step()
    print("python train windows_per_s=%.0f threads=%d torch=%s" % (o.steps * o.batch / (time.perf_counter() - t0),
                                                                 torch.get_num_threads(), torch.__version__))


def main():
    p = argparse.ArgumentParser()
    p.add_argument("what", choices=["plan", "train"])
    p.add_argument("--state", type=int, default=15)
    p.add_argument("--action", type=int, default=39)
    p.add_argument("--hidden", default="256,256,256,256")
    p.add_argument("--samples", type=int, default=600)
    p.add_argument("--horizon", type=int, default=3)
    p.add_argument("--iterations", type=int, default=3)
    p.add_argument("--elites", type=int, default=20)
    p.add_argument("--beta", type=float, default=0.2)
    p.add_argument("--threads", type=int, default=1)
    p.add_argument("--repeats", type=int, default=15)
    p.add_argument("--batch", type=int, default=64)
    p.add_argument("--steps", type=int, default=200)
    o = p.parse_args()
    torch.set_num_threads(o.threads)
    torch.manual_seed(0)
    bench_plan(o) if o.what == "plan" else bench_train(o)


if __name__ == "__main__":
    main()
