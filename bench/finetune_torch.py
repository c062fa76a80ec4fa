#!/usr/bin/env python3
"""GEM's 5000-update fine-tune in PyTorch on the CPU, for `gem bench` to compare against.

The same loop as `network_finetune5k_*` of `gem bench`: the edge MLP 26 -> 32 -> 32 -> 32 -> 32
-> 1 (ReLU between), a state's reward the mean of the MLP over its ordered pairs, each update on
16 regression states, 16 positives and 16 negatives (loss: mean squared error to the targets plus
the mean ranking hinge max(0, R(s-) - R(s+))), gradient-norm clipping at 1.0, then Adam with
learning rate 3e-4. The batches are built once (a pool of 32, cycled), so that the figure is the
network's and the optimiser's, as on our side.

    python3 bench/finetune_torch.py [--json] [--threads T] [--reps N] [--updates U]

Prints one JSON object with `finetune5k_dense_s` and `finetune5k_one_edge_s` (the median over
the repetitions of the process's CPU time, in seconds per 5000 updates: with `--updates U` the
time of U updates is scaled by 5000/U), the same in wall time as `finetune5k_dense_wall_s` and
`finetune5k_one_edge_wall_s`, or `{"skipped": reason}` when torch cannot be imported. `gem bench`
compares CPU time with its own CPU time and wall time with its own wall time.
"""

import argparse
import json
import statistics
import sys
import time

OBS_PER_OBJECT = 13
EDGE_FEATURES = 2 * OBS_PER_OBJECT
WIDTH = 32
HIDDEN_LAYERS = 4
STATES_PER_GROUP = 16
BATCH_POOL = 32
OBJECTS = 4


def dense_pairs(n):
    return [p for i in range(n) for j in range(i + 1, n) for p in ((i, j), (j, i))]


def make_network(torch):
    layers = []
    inputs = EDGE_FEATURES
    for _ in range(HIDDEN_LAYERS):
        layers += [torch.nn.Linear(inputs, WIDTH), torch.nn.ReLU()]
        inputs = WIDTH
    layers.append(torch.nn.Linear(inputs, 1))
    return torch.nn.Sequential(*layers)


def random_observations(torch, generator, states):
    """States of OBJECTS objects, each object [x, y, angle, colour one-hot(5), shape one-hot(5)]."""
    obs = torch.zeros(states, OBJECTS, OBS_PER_OBJECT)
    obs[:, :, 0:2] = torch.rand(states, OBJECTS, 2, generator=generator) * 30.0 - 15.0
    obs[:, :, 2] = torch.rand(states, OBJECTS, generator=generator) * 6.28 - 3.14
    colour = torch.randint(0, 5, (states, OBJECTS), generator=generator)
    shape = torch.randint(0, 5, (states, OBJECTS), generator=generator)
    obs.scatter_(2, (3 + colour).unsqueeze(2), 1.0)
    obs.scatter_(2, (8 + shape).unsqueeze(2), 1.0)
    return obs


def edge_batch(torch, observations, pairs):
    """[states * pairs, 26] rows [x_i | x_j], a state's pairs consecutive."""
    i = torch.tensor([a for a, _ in pairs])
    j = torch.tensor([b for _, b in pairs])
    rows = torch.cat([observations[:, i, :], observations[:, j, :]], dim=2)
    return rows.reshape(-1, EDGE_FEATURES).contiguous()


def finetune_seconds(torch, pairs, updates, seed):
    generator = torch.Generator().manual_seed(seed)
    torch.manual_seed(seed)
    net = make_network(torch)
    optimiser = torch.optim.Adam(net.parameters(), lr=3e-4)
    states = 3 * STATES_PER_GROUP
    pool = [
        edge_batch(torch, random_observations(torch, generator, states), pairs)
        for _ in range(BATCH_POOL)
    ]
    targets = torch.rand(STATES_PER_GROUP, generator=generator)
    count = len(pairs)
    start_cpu, start_wall = time.process_time(), time.perf_counter()
    for step in range(updates):
        features = pool[step % BATCH_POOL]
        rewards = net(features).reshape(states, count).mean(dim=1)
        regression = rewards[:STATES_PER_GROUP]
        positives = rewards[STATES_PER_GROUP : 2 * STATES_PER_GROUP]
        negatives = rewards[2 * STATES_PER_GROUP :]
        loss = torch.mean((regression - targets) ** 2) + torch.mean(
            torch.relu(negatives - positives)
        )
        optimiser.zero_grad()
        loss.backward()
        torch.nn.utils.clip_grad_norm_(net.parameters(), 1.0)
        optimiser.step()
    return time.process_time() - start_cpu, time.perf_counter() - start_wall


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--json", action="store_true", help="print one JSON object only")
    parser.add_argument("--threads", type=int, default=1, help="torch's intra-op threads")
    parser.add_argument("--reps", type=int, default=3, help="repetitions (the median is kept)")
    parser.add_argument("--updates", type=int, default=5000, help="updates timed per fine-tune")
    args = parser.parse_args()
    if args.updates < 1 or args.reps < 1 or args.threads < 1:
        parser.error("--updates, --reps and --threads must be positive")
    try:
        import torch
    except ImportError as err:
        print(json.dumps({"skipped": f"torch is not importable ({err})"}))
        return 0
    torch.set_num_threads(args.threads)
    result = {
        "torch_version": torch.__version__,
        "threads": args.threads,
        "updates_timed": args.updates,
        "reps": args.reps,
    }
    for label, pairs in (("dense", dense_pairs(OBJECTS)), ("one_edge", [(0, 1), (1, 0)])):
        times = [finetune_seconds(torch, pairs, args.updates, seed) for seed in range(args.reps)]
        scale = 5000 / args.updates
        result[f"finetune5k_{label}_s"] = statistics.median(t[0] for t in times) * scale
        result[f"finetune5k_{label}_wall_s"] = statistics.median(t[1] for t in times) * scale
        if not args.json:
            print(f"{label}: {result[f'finetune5k_{label}_s']:.3f} s", file=sys.stderr)
    print(json.dumps(result))
    return 0


if __name__ == "__main__":
    sys.exit(main())
