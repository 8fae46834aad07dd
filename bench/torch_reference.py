#!/usr/bin/env python3
"""PyTorch reference for `curriculum bench agent`'s DDQN update (optional; see bench/README.md).

The same update as src/agent/mod.rs `Agent::learn`, written the way a PyTorch user would:
  net 15-1024-1024-21 (ReLU), batch 64, prioritised replay (sum tree, 300,000 slots,
  20,000 stored, alpha 0.6, beta 0.5), Adam (lr 1e-4, eps 1e-7), gamma 0.99,
  PER-weighted Huber loss, hard target copy every 1000 updates.

  a* = argmax_a Q_on(s', a)                      (online net picks)
  y  = r + gamma * (1 - terminated) * Q_tg(s', a*)   (target net evaluates; truncated
                                                  steps still bootstrap)
  L  = mean_i w_i * huber(Q_on(s_i, a_i) - y_i),  w_i = (N P(i))^-beta / max_j w_j

Prints updates/s for the whole update (sampling + priorities included) and for the
network part alone (forwards, backward, Adam), median over --reps repetitions.
"""
import argparse
import copy
import os
import statistics
import time

# OpenMP threads that spin while they wait collapse on a shared, oversubscribed machine
# (measured here under load ~14: 1.7 updates/s spinning vs 13.6 passive). Passive is the
# fair setting beside other jobs; set OMP_WAIT_POLICY=ACTIVE to override.
os.environ.setdefault("OMP_WAIT_POLICY", "PASSIVE")

import numpy as np  # noqa: E402
import torch  # noqa: E402
import torch.nn as nn  # noqa: E402
import torch.nn.functional as F  # noqa: E402


class SumTree:
    """Array sum tree; stratified sampling vectorised over the batch with numpy."""

    def __init__(self, capacity):
        self.cap = 1
        while self.cap < capacity:
            self.cap *= 2
        self.tree = np.zeros(2 * self.cap, dtype=np.float64)

    def set(self, idx, prio):
        idx = np.asarray(idx) + self.cap
        self.tree[idx] = prio
        idx //= 2
        while idx[0] >= 1:
            self.tree[idx] = self.tree[2 * idx] + self.tree[2 * idx + 1]
            idx //= 2

    def total(self):
        return self.tree[1]

    def sample(self, n, rng):
        seg = self.total() / n
        u = (np.arange(n) + rng.random(n)) * seg
        idx = np.ones(n, dtype=np.int64)
        while idx[0] < self.cap:
            left = 2 * idx
            lv = self.tree[left]
            go_right = u >= lv
            u = np.where(go_right, u - lv, u)
            idx = np.where(go_right, left + 1, left)
        return idx - self.cap


def main():
    p = argparse.ArgumentParser()
    p.add_argument("--threads", type=int, default=2)
    p.add_argument("--updates", type=int, default=200)
    p.add_argument("--reps", type=int, default=5)
    p.add_argument("--hidden", type=str, default="1024,1024")
    args = p.parse_args()
    torch.set_num_threads(args.threads)
    torch.manual_seed(0)
    rng = np.random.default_rng(2)
    n_in, n_out, batch, cap, stored = 15, 21, 64, 300_000, 20_000
    alpha, beta, gamma = 0.6, 0.5, 0.99
    sizes = [n_in] + [int(h) for h in args.hidden.split(",")] + [n_out]
    layers = []
    for i, (a, b) in enumerate(zip(sizes, sizes[1:])):
        layers.append(nn.Linear(a, b))
        if i + 2 < len(sizes):
            layers.append(nn.ReLU())
    net = nn.Sequential(*layers)
    target = copy.deepcopy(net)
    opt = torch.optim.Adam(net.parameters(), lr=1e-4, eps=1e-7)

    obs = torch.empty(cap, n_in)
    next_obs = torch.empty(cap, n_in)
    obs[:stored] = torch.from_numpy(rng.uniform(-1, 1, (stored, n_in)).astype(np.float32))
    next_obs[:stored] = torch.from_numpy(rng.uniform(-1, 1, (stored, n_in)).astype(np.float32))
    actions = torch.from_numpy(rng.integers(0, n_out, cap))
    rewards = torch.from_numpy(rng.uniform(-0.11, 0.1, cap).astype(np.float32))
    term = torch.from_numpy((rng.random(cap) < 0.01).astype(np.float32))
    tree = SumTree(cap)
    tree.set(np.arange(stored), np.ones(stored))
    max_prio = 1.0
    updates = 0

    def net_update(idx, w):
        nonlocal updates
        s, s2 = obs[idx], next_obs[idx]
        with torch.no_grad():
            a_star = net(s2).argmax(1, keepdim=True)
            q_tg = target(s2).gather(1, a_star).squeeze(1)
            y = rewards[idx] + gamma * (1.0 - term[idx]) * q_tg
        q = net(s).gather(1, actions[idx].unsqueeze(1)).squeeze(1)
        td = q - y
        loss = (w * F.huber_loss(q, y, reduction="none", delta=1.0)).mean()
        opt.zero_grad(set_to_none=False)
        loss.backward()
        opt.step()
        updates += 1
        if updates % 1000 == 0:
            target.load_state_dict(net.state_dict())
        return td.detach().abs().numpy()

    def full_update():
        nonlocal max_prio
        idx = tree.sample(batch, rng)
        p = tree.tree[idx + tree.cap] / tree.total()
        w = (stored * p) ** (-beta)
        w = torch.from_numpy((w / w.max()).astype(np.float32))
        td = net_update(torch.from_numpy(idx), w)
        prio = (td + 1e-6) ** alpha
        max_prio = max(max_prio, float(prio.max()))
        tree.set(idx, prio)

    fixed_idx = torch.from_numpy(rng.integers(0, stored, batch))
    fixed_w = torch.ones(batch)
    for _ in range(5):
        full_update()
    full, netonly = [], []
    for _ in range(args.reps):
        t = time.perf_counter()
        for _ in range(args.updates):
            full_update()
        full.append(args.updates / (time.perf_counter() - t))
        t = time.perf_counter()
        for _ in range(args.updates):
            net_update(fixed_idx, fixed_w)
        netonly.append(args.updates / (time.perf_counter() - t))
    name = "-".join(map(str, sizes))
    print(
        f"torch {torch.__version__}, {torch.get_num_threads()} threads,"
        f" OMP_WAIT_POLICY={os.environ['OMP_WAIT_POLICY']}, net {name}, batch {batch}"
    )
    print(
        f"torch ddqn update (PER sampling + priorities + net): median {statistics.median(full):.1f} updates/s"
        f" (min {min(full):.1f}, max {max(full):.1f}, {args.reps} reps of {args.updates})"
    )
    print(
        f"torch ddqn update, net part only (3 forwards, backward, Adam): median {statistics.median(netonly):.1f} updates/s"
        f" (min {min(netonly):.1f}, max {max(netonly):.1f})"
    )


if __name__ == "__main__":
    main()
