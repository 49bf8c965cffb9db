"""Throughput and memory of a summary sweep: N paper variants (a grid over f_nd and friction),
in process and on a Dask LocalCluster (2 worker processes), with peak RSS of each.

    python python/examples/sweep_scale.py            # 10,000 runs
    python python/examples/sweep_scale.py --runs 200 # quick
"""

from __future__ import annotations

import argparse
import math
import resource
import time

import bracing


def peak_rss_mb() -> float:
    """This process's peak resident set (MB; Linux reports kB)."""
    return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024


def cpu_seconds() -> float:
    r = resource.getrusage(resource.RUSAGE_SELF)
    return r.ru_utime + r.ru_stime


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--runs", type=int, default=10_000)
    ap.add_argument("--no-dask", action="store_true")
    args = ap.parse_args()
    side = math.isqrt(args.runs)
    base = bracing.Scenario.paper()
    t0 = time.perf_counter()
    scenarios, _ = bracing.grid(
        base,
        {
            "controller.force_target[0]": [10.0 + 30.0 * i / side for i in range(side)],
            "contacts[0].friction": [0.2 * i / side for i in range(side)],
        },
    )
    n = len(scenarios)
    built = time.perf_counter() - t0
    print(f"grid of {n} scenarios built in {built:.1f} s, RSS {peak_rss_mb():.0f} MB")
    t0, c0 = time.perf_counter(), cpu_seconds()
    local = bracing.sweep(scenarios, record="summary")
    wall, cpu = time.perf_counter() - t0, cpu_seconds() - c0
    failed = local["error"].notna().sum()
    # On a shared machine the wall figure depends on the load; the CPU time per run does not
    # (much): 2 / (CPU s per run) is the rate on two idle cores.
    print(
        f"in process: {n} runs in {wall:.1f} s = {n / wall:.0f} runs/s ({failed} failed); "
        f"{cpu / n * 1e3:.2f} ms CPU per run = {2 * n / cpu:.0f} runs/s on 2 idle cores; "
        f"peak RSS {peak_rss_mb():.0f} MB"
    )
    if args.no_dask:
        return
    import distributed

    with (
        distributed.LocalCluster(
            n_workers=2, threads_per_worker=1, processes=True, dashboard_address=None
        ) as cluster,
        distributed.Client(cluster) as client,
    ):
        # Each worker runs its chunk on one thread: two processes on two cores.
        c_workers = sum(client.run(cpu_seconds).values())
        t0 = time.perf_counter()
        dask = bracing.sweep(scenarios, record="summary", executor=client.get_executor(), workers=1)
        dwall = time.perf_counter() - t0
        dcpu = sum(client.run(cpu_seconds).values()) - c_workers
        worker_rss = client.run(peak_rss_mb)
    same = dask.drop(columns=["wall_time", "real_time_factor"]).equals(
        local.drop(columns=["wall_time", "real_time_factor"])
    )
    print(
        f"Dask LocalCluster(2 processes): {n / dwall:.0f} runs/s = {wall / dwall:.0%} of in "
        f"process; {dcpu / n * 1e3:.2f} ms worker CPU per run = {2 * n / dcpu:.0f} runs/s on 2 "
        f"idle cores ({cpu / dcpu:.0%} of in process); client peak RSS {peak_rss_mb():.0f} MB, "
        f"workers {', '.join(f'{v:.0f}' for v in worker_rss.values())} MB; identical: {same}"
    )


if __name__ == "__main__":
    main()
