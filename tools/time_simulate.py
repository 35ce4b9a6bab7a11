#!/usr/bin/env python3
"""Times `kaspar-teach simulate` beside the NumPy version of the same game (tools/numpy_simulate.py), as whole
processes, paired: each round runs NumPy, simulate on one thread and simulate on every core, one after the
other, so that what the machine is doing meanwhile falls on all three alike. Prints each run and the medians,
per trial, and how many times faster simulate is.

    cargo build --release
    python3 tools/time_simulate.py                # 1 000 000 groups, seed 2, 5 rounds
    python3 tools/time_simulate.py --groups 200000 --rounds 3 --bin target/release/kaspar-teach
"""

import argparse
import json
import os
import statistics
import subprocess
import sys
import time

HERE = os.path.dirname(os.path.abspath(__file__))


def timed(cmd):
    """Wall time of a whole process, and its JSON."""
    started = time.perf_counter()
    out = subprocess.run(cmd, check=True, capture_output=True, text=True).stdout
    return time.perf_counter() - started, json.loads(out)


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--groups", type=int, default=1_000_000)
    parser.add_argument("--seed", type=int, default=2)
    parser.add_argument("--rounds", type=int, default=5)
    parser.add_argument("--bin", default=os.path.join(HERE, "..", "target", "release", "kaspar-teach"))
    parser.add_argument("--python", default=sys.executable)
    args = parser.parse_args()
    cores = os.cpu_count() or 1
    runs = {
        "numpy (1 thread)": [args.python, os.path.join(HERE, "numpy_simulate.py"),
                             "--groups", str(args.groups), "--seed", str(args.seed)],
        "simulate --threads 1": [args.bin, "simulate", "--groups", str(args.groups), "--seed",
                                 str(args.seed), "--threads", "1", "--json"],
        f"simulate --threads {cores}": [args.bin, "simulate", "--groups", str(args.groups), "--seed",
                                        str(args.seed), "--threads", str(cores), "--json"],
    }
    # NumPy's single thread: its BLAS may not start threads of its own
    os.environ.setdefault("OMP_NUM_THREADS", "1")
    os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")
    times = {name: [] for name in runs}
    trials = {}
    for r in range(args.rounds):
        for name, cmd in runs.items():
            s, out = timed(cmd)
            times[name].append(s)
            trials[name] = out["trials"]
            print(f"round {r + 1}: {name}: {s:.3f} s, {out['trials']} trials", file=sys.stderr)
    print(f"{args.groups} groups, seed {args.seed}, median of {args.rounds} whole processes, "
          f"{cores} cores ({os.uname().machine}):")
    per_trial = {}
    for name in runs:
        med = statistics.median(times[name])
        per_trial[name] = med / trials[name] * 1e9
        print(f"  {name:24} {med:7.3f} s  {trials[name]:>10} trials  {per_trial[name]:7.1f} ns a trial")
    base = per_trial["numpy (1 thread)"]
    for name in list(runs)[1:]:
        print(f"  {name}: {base / per_trial[name]:.1f} times NumPy per trial")


if __name__ == "__main__":
    main()
