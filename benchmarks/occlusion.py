"""Where FAT-OCC's extra time goes: its parts timed over the recorded states of a real trial.

    python benchmarks/occlusion.py [N] [M]

Records a whole fat_occ trial (bottom_left, seed 0, the paper's parameters but N; default
N = 50, M = 10), then replays its states in order, every shepherd of every step, as the
kernel meets them (each shepherd's visiting order carried from step to step): first only
the distances and |N'_k| every variant needs, then that plus the sort
(``_sort_by_distance``), then plus the whole of ``occlusion_visible`` (unit offsets and
the kept test). Replaying a real trial matters: one state timed in a loop lets the branch
predictor learn it, which a trial never does. Also the shepherd law of FAT and FAT-OCC
over the same states (``shepherd_moves``), whose difference is FAT-OCC's extra cost.
Times are CPU microseconds (best of repeats); the load average is printed.
"""

from __future__ import annotations

import os
import sys
import time
from functools import partial

import numpy as np

import shepherding.kernel as kernel
from shepherding import Params, initial_state, kernel_cache

kernel_cache.install(__file__)  # its replays inline kernel code: stamped with the kernel

REPEATS, ROUNDS = 3, 5


@kernel_cache.kernel_jit  # as the kernel is: reference counting would add its cost back
def _replay(part, path, shepherd_path, theta, r_shepherd, work, repeats):
    """part 0: distances and |N'_k|; 1: and the sort; 2: and occlusion_visible."""
    distance, kept = work[2], work[6]
    total = 0
    for _ in range(repeats):
        for t in range(path.shape[0]):
            sheep = path[t]
            for k in range(shepherd_path.shape[1]):
                qx, qy = shepherd_path[t, k, 0], shepherd_path[t, k, 1]
                kernel._distances_from(sheep, qx, qy, distance)
                n_seen = 0
                for j in range(sheep.shape[0]):
                    n_seen += 0.0 < distance[j] < r_shepherd
                if part == 1:
                    kernel._sort_by_distance(work[8][k], distance, work[3], work[5], work[1])
                elif part == 2:
                    kernel.occlusion_visible(sheep, qx, qy, distance, n_seen, theta, work, k)
                total += n_seen + kept[0]
    return total


@kernel_cache.kernel_jit
def _replay_law(rule, path, shepherd_path, model, work, distances, views, law, repeats):
    move, present, noise = law
    for _ in range(repeats):
        for t in range(path.shape[0]):
            kernel.sheep_shepherd_distances(path[t], shepherd_path[t], distances)
            kernel.shepherd_moves(
                rule,
                path[t],
                shepherd_path[t],
                present,
                present,
                noise,
                model,
                move,
                work,
                views,
                distances,
            )
    return move[0, 0]


def _best_us(run, calls: int) -> float:
    run(1)  # compile, warm
    best = np.inf
    for _ in range(ROUNDS):
        start = time.process_time()
        run(REPEATS)
        best = min(best, (time.process_time() - start) / REPEATS)
    return best / calls * 1e6


def main(N: int = 50, M: int = 10) -> None:
    params = Params(N=N)
    sheep, shepherds = initial_state("bottom_left", M, 0, params)
    trajectory = kernel.simulate_fast("fat_occ", sheep, shepherds, params, record=True).trajectory
    path, shepherd_path = trajectory.sheep[:-1], trajectory.shepherds[:-1]
    steps = len(path)
    print(f"fat_occ N={N} M={M}: {steps} steps replayed; load average {os.getloadavg()[0]:.2f}")
    per = {}
    parts = ("distances and |N'_k|", "+ sort", "+ offsets and kept test")
    for part, name in enumerate(parts):
        work = kernel.shepherd_work(N, M)
        run = partial(_replay, part, path, shepherd_path, params.theta, params.r_shepherd, work)
        per[part] = _best_us(run, steps * M)
        print(f"  {name:26s} {per[part]:6.3f} us per shepherd and step")
    print(
        f"  sort {per[1] - per[0]:.3f}, offsets and kept test {per[2] - per[1]:.3f}, "
        f"occlusion_visible {per[2] - per[0]:.3f} us per shepherd and step"
    )
    model, law_us = kernel.pack_model(params), {}
    for algorithm in ("fat", "fat_occ"):
        work, distances = kernel.shepherd_work(N, M), np.empty((M, N))
        rule = kernel.rule_codes(algorithm)
        views = kernel.view_work(1, M)
        law = (np.empty((M, 2)), np.ones(M, np.bool_), np.empty((0, 0, 2)))
        run = partial(_replay_law, rule, path, shepherd_path, model, work, distances, views, law)
        law_us[algorithm] = us = _best_us(run, steps)
        print(f"  shepherd_moves {algorithm:8s} {us:6.2f} us per step (with the table)")
    extra = law_us["fat_occ"] - law_us["fat"]
    print(
        f"  FAT-OCC's extra: {extra:.2f} us per step, {extra / M:.3f} us per shepherd; "
        f"load average {os.getloadavg()[0]:.2f}"
    )


if __name__ == "__main__":
    main(*(int(a) for a in sys.argv[1:3]))
