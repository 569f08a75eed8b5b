#!/usr/bin/env python3
"""scikit-learn's exact KDTree and BallTree on the cases `benches/knownness_real.rs`
dumps (run it with DOIE_BENCH_DUMP=DIR): build plus one update's batch of queries,
k = 1, one thread. Checks the distances against the scan's to f32 rounding.

    python3 scripts/knownness_sklearn.py DIR

Needs numpy and scikit-learn (pip install numpy scikit-learn).
"""
import glob
import json
import os
import sys
import time

import numpy as np
from sklearn.neighbors import BallTree, KDTree


def median_time(f, n):
    ts = []
    for _ in range(n):
        t0 = time.perf_counter()
        f()
        ts.append(time.perf_counter() - t0)
    return sorted(ts)[len(ts) // 2]


def main(folder):
    for meta_path in sorted(glob.glob(os.path.join(folder, "*.json"))):
        meta = json.load(open(meta_path))
        base = meta_path[: -len(".json")]
        d = meta["dim"]
        pts = np.fromfile(base + ".points.f32", dtype="<f4").reshape(-1, d)
        qs = np.fromfile(base + ".queries.f32", dtype="<f4").reshape(-1, d)
        want = np.fromfile(base + ".nearest.f32", dtype="<f4").astype(np.float64)
        # scikit-learn computes in float64.
        p64, q64 = pts.astype(np.float64), qs.astype(np.float64)
        print(f"== {meta['name']}: {len(pts)} points, {len(qs)} queries")
        for cls in (KDTree, BallTree):
            tree = cls(p64, leaf_size=40)
            dist, _ = tree.query(q64, k=1)
            got = dist[:, 0] ** 2
            err = np.max(np.abs(got - want) / np.maximum(want, 1e-30))
            assert err < 1e-5, f"{cls.__name__} differs from the scan: {err}"
            build = median_time(lambda: cls(p64, leaf_size=40), 3)
            query = median_time(lambda: tree.query(q64, k=1), 3)
            print(
                f"   {cls.__name__:8} build {build * 1e3:9.2f} ms  query {query * 1e3:9.2f} ms"
                f"  build + query {(build + query) * 1e3:9.2f} ms  (max rel. diff {err:.1e})"
            )


if __name__ == "__main__":
    if len(sys.argv) != 2:
        sys.exit(__doc__)
    main(sys.argv[1])
