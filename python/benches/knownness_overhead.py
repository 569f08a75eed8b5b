"""The Python overhead of doie.Knownness.knownness: the Python call (NumPy in, NumPy
out, checks, GIL release) against the same library call timed inside Rust, on the same
object and arrays, in alternating pairs.

Per run folder (a run's visited.csv, e.g. a `--method random` run): a covering set of
its first 100,000 visited next states, each with an action uniform in the task's bounds
(what the random policy took), at epsilon 0 under the task's DOIE preset scaling
(as `cargo bench --bench knownness_real` builds its sets); queries as an update makes
them: 256 visited states, each with 30 candidate actions (7,680 queries).

    python python/benches/knownness_overhead.py runs/pointmaze/random/seed0 runs/hopper/random/seed0
"""

import argparse
import csv
import json
import platform
import statistics
import time
from pathlib import Path

import numpy as np

import doie


def visited_states(run: Path, n: int, obs_dim: int) -> np.ndarray:
    rows = []
    with open(run / "visited.csv") as f:
        r = csv.reader(f)
        next(r)
        for row in r:
            if int(float(row[1])) > 0:  # next states (step 0 is the reset)
                rows.append([float(x) for x in row[2 : 2 + obs_dim]])
                if len(rows) == n:
                    break
    if len(rows) < n:
        raise SystemExit(f"{run}: only {len(rows)} visited next states, need {n}")
    return np.asarray(rows, dtype=np.float32)


def bench(run: Path, points: int, states: int, cands: int, pairs: int) -> dict:
    # The run's own spec.json: dimensions and action bounds, in any build.
    spec = json.loads((run / "spec.json").read_text())
    spec_task = spec["name"]
    o, a = spec["obs_dim"], spec["act_dim"]
    rng = np.random.default_rng(0)
    lo, hi = np.asarray(spec["action_low"]), np.asarray(spec["action_high"])
    s = visited_states(run, points, o)
    acts = rng.uniform(lo, hi, (points, a)).astype(np.float32)
    kn = doie.Knownness(spec_task, "doie", settings={"explore.doie.epsilon": 0.0})
    kn.observe(s, acts)
    qs = s[rng.choice(points, states, replace=False)]
    qa = rng.uniform(lo, hi, (states, cands, a)).astype(np.float32)
    for _ in range(5):  # warm-up: the module's choice of search settles
        kn.knownness(qs, qa)
        kn._time_rust(qs, qa, 1)
    py, rs = [], []
    for _ in range(pairs):
        t = time.perf_counter()
        kn.knownness(qs, qa)
        py.append(time.perf_counter() - t)
        rs.append(kn._time_rust(qs, qa, 1)[0])
    return {
        "task": spec_task,
        "points": kn.covering_points,
        "queries": states * cands,
        "python_ms": statistics.median(py) * 1e3,
        "rust_ms": statistics.median(rs) * 1e3,
    }


def main():
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("runs", nargs="+", type=Path)
    p.add_argument("--points", type=int, default=100_000)
    p.add_argument("--states", type=int, default=256)
    p.add_argument("--candidates", type=int, default=30)
    p.add_argument("--pairs", type=int, default=101)
    args = p.parse_args()
    cpu = "unknown CPU"
    try:
        for line in open("/proc/cpuinfo"):
            if line.startswith("model name"):
                cpu = line.split(":", 1)[1].strip()
                break
    except OSError:
        pass
    print(f"machine: {cpu}, {platform.python_implementation()} {platform.python_version()}, "
          f"numpy {np.__version__}, doie {doie.__version__}; one thread (the call is single-threaded)")
    print("task, covering points, queries, median Python call [ms], median Rust call [ms], ratio")
    for run in args.runs:
        r = bench(run, args.points, args.states, args.candidates, args.pairs)
        ratio = r["python_ms"] / r["rust_ms"]
        print(f"{r['task']}, {r['points']}, {r['queries']}, {r['python_ms']:.3f}, {r['rust_ms']:.3f}, {ratio:.3f}")


if __name__ == "__main__":
    main()
