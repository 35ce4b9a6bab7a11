#!/usr/bin/env python3
"""The study's game as a researcher would simulate it in NumPy: many groups at once, vectorised over groups,
on one thread. The same game as `kaspar-teach simulate` (three locations, six toys placed at random, one
problem per location; a softmax choice at beta over the location's Q row, its entropy said before each guess;
the simulated children press green for the right toy unless they slip (false negative) and green for a wrong
one by mistake (false positive); Q moves by alpha towards the press; a problem is solved by two consecutive
greens for the same toy, given up after 30 trials), with NumPy's own random numbers: its statistics agree with
`simulate`'s to the sampling error, not to the bit.

    python3 tools/numpy_simulate.py --groups 1000000 --seed 2 > numpy.json

prints the statistics as JSON (the keys of `simulate --json` that it computes).
"""

import argparse
import json
import time

import numpy as np


def entropy_bits(p):
    """Entropy in bits of each row of probabilities."""
    with np.errstate(divide="ignore", invalid="ignore"):
        logs = np.where(p > 0, np.log2(p), 0.0)
    return -(p * logs).sum(axis=1)


def simulate(groups, seed, alpha=0.6, beta=8.0, false_positive=0.03, false_negative=0.007,
             toys=6, locations=3, max_trials=30):
    rng = np.random.default_rng(seed)
    # three distinct toys per group, in random order
    truth = np.argsort(rng.random((groups, toys)), axis=1)[:, :locations]
    by_trial_sum = np.zeros(max_trials)
    by_trial_sq = np.zeros(max_trials)
    by_trial_n = np.zeros(max_trials, dtype=np.int64)
    trials_per_problem = []
    solved_count = 0
    persev = win_shifts = lucky = false_pos = false_neg = 0
    final_entropy = []
    for location in range(locations):
        q = np.zeros((groups, toys))
        active = np.arange(groups)
        prev_guess = np.full(groups, -1)
        prev_green = np.zeros(groups, dtype=bool)
        last_entropy = np.zeros(groups)
        right_toy = truth[:, location]
        for t in range(max_trials):
            if active.size == 0:
                break
            qa = q[active]
            w = np.exp(beta * (qa - qa.max(axis=1, keepdims=True)))
            p = w / w.sum(axis=1, keepdims=True)
            h = entropy_bits(p)
            cum = np.cumsum(w, axis=1)
            u = rng.random(active.size) * cum[:, -1]
            guess = np.minimum((cum <= u[:, None]).sum(axis=1), toys - 1)
            right = guess == right_toy[active]
            u2 = rng.random(active.size)
            green = np.where(right, u2 >= false_negative, u2 < false_positive)

            by_trial_sum[t] += h.sum()
            by_trial_sq[t] += (h * h).sum()
            by_trial_n[t] += h.size
            last_entropy[active] = h
            pg, pgreen = prev_guess[active], prev_green[active]
            if t == 0:
                lucky += int(right.sum())
            else:
                persev += int(((pg == guess) & ~pgreen).sum())
                win_shifts += int(((pg != guess) & pgreen).sum())
            false_pos += int((green & ~right).sum())
            false_neg += int((~green & right).sum())

            reward = np.where(green, 1.0, -1.0)
            q[active, guess] += alpha * (reward - q[active, guess])
            solved = green & pgreen & (pg == guess)
            prev_guess[active] = guess
            prev_green[active] = green
            done = solved | (t + 1 >= max_trials)
            solved_count += int(solved.sum())
            trials_per_problem.append(np.full(int(done.sum()), t + 1))
            final_entropy.append(last_entropy[active[done]])
            active = active[~done]
    tpp = np.concatenate(trials_per_problem)
    fe = np.concatenate(final_entropy)
    problems = tpp.size
    trials = int(tpp.sum())
    by_trial = []
    for t in range(max_trials):
        n = int(by_trial_n[t])
        if n == 0:
            break
        mean = by_trial_sum[t] / n
        var = (by_trial_sq[t] - by_trial_sum[t] ** 2 / n) / (n - 1) if n > 1 else 0.0
        by_trial.append({"trial": t + 1, "n": n, "mean": mean, "sd": float(np.sqrt(max(var, 0.0)))})
    return {
        "groups": groups,
        "problems": problems,
        "trials": trials,
        "solved": solved_count,
        "unsolved": problems - solved_count,
        "trials_per_problem": {"mean": float(tpp.mean()), "sd": float(tpp.std(ddof=1)),
                               "min": int(tpp.min()), "max": int(tpp.max())},
        "perseverative_errors": persev,
        "win_shifts": win_shifts,
        "lucky_first_guesses": lucky,
        "incorrect_feedback": {"false_positives": false_pos, "false_negatives": false_neg},
        "final_entropy": {"mean": float(fe.mean()), "sd": float(fe.std(ddof=1))},
        "entropy_by_trial": by_trial,
    }


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--groups", type=int, default=100000)
    parser.add_argument("--seed", type=int, default=1)
    args = parser.parse_args()
    started = time.perf_counter()
    result = simulate(args.groups, args.seed)
    result["elapsed_s"] = time.perf_counter() - started
    print(json.dumps(result))


if __name__ == "__main__":
    main()
