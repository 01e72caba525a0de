"""What the support index behind ``ilkit eval --shift`` costs, exact and projected, and how often the
projection agrees with the exact search.

Synthetic demonstrations of one task in 39 dimensions (Meta-World's observation size): 200-step episodes,
each one of 10 smooth paths with its own small offset and jitter; queries: 2,000 states, half of them
demonstration states plus small noise, half pushed off by a larger step. For each N it fits ``Support`` exactly and with the random projection
(``exact_limit`` forced either way) and reports fit seconds, ms per 1,000 queried states, and the share
of queries whose in/out-of-support verdict the projection gives as the exact search does.

    python benchmarks/support_index.py [--sizes 10000,50000,200000] [--json]
"""

from __future__ import annotations

import argparse
import json
import time

import numpy as np

from ilkit.data.support import Support


def walks(n: int, dim: int, length: int, seed: int) -> tuple[np.ndarray, np.ndarray]:
    """``n`` states of demos of one task: each episode one of 10 smooth paths, offset and jittered a little."""
    rng = np.random.default_rng(seed)
    episodes = -(-n // length)
    paths = np.cumsum(rng.standard_normal((10, length, dim)) * 0.05, axis=1)
    x = (paths[rng.integers(0, 10, episodes)] + rng.standard_normal((episodes, 1, dim)) * 0.05
         + rng.standard_normal((episodes, length, dim)) * 0.01)
    return x.reshape(-1, dim)[:n], np.repeat(np.arange(episodes), length)[:n]


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--sizes", default="10000,50000,200000")
    ap.add_argument("--json", action="store_true")
    args = ap.parse_args()
    rows = []
    for n in (int(v) for v in args.sizes.split(",")):
        x, ep = walks(n, 39, 200, seed=0)
        rng = np.random.default_rng(1)
        near = x[rng.integers(0, n, 1000)] + rng.standard_normal((1000, 39)) * 0.02
        far = x[rng.integers(0, n, 1000)] + rng.standard_normal((1000, 39)) * 0.1
        queries = np.concatenate([near, far])
        verdicts = {}
        for kind, limit in (("exact", n + 1), ("projected", 0)):
            t0 = time.perf_counter()
            sup = Support.fit(x, ep, exact_limit=limit)
            fit_s = time.perf_counter() - t0
            t0 = time.perf_counter()
            d = sup.distance(queries)
            query_ms = (time.perf_counter() - t0) / len(queries) * 1000 * 1000
            verdicts[kind] = d > sup.threshold
            rows.append({"states": n, "index": kind, "fit_s": round(fit_s, 2), "ms_per_1000_queries": round(query_ms, 1),
                         "out_of_support": round(float(verdicts[kind].mean()), 3)})
        rows[-1]["agrees_with_exact"] = round(float((verdicts["exact"] == verdicts["projected"]).mean()), 3)
    if args.json:
        print(json.dumps(rows))
        return
    for r in rows:
        print("  ".join(f"{k}={v}" for k, v in r.items()))


if __name__ == "__main__":
    main()
