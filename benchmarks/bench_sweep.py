"""Throughput of a robustness sweep on 1 and 2 local Dask workers, and Dask's per-task cost.

A 64-sample sweep of sim1_pp (m1, m2 within +-10 %, fmu-cs, 5 s runs at h = 1 ms, no
logs) runs, in one invocation:

- in a plain loop in this process (``run_sample`` one after the other: the floor);
- through :func:`experiments.sweep.run_sweep` on a LocalCluster of 1 worker, then of 2
  workers (the whole pipeline: submission, results streamed into the CSV, final table);
- in two plain processes, each looping over half the samples: the parallel ceiling of
  the machine at that moment (on a shared machine, other users' load lowers it).

Each cluster is started and warmed up (imports, the FMU written to a worker file)
before it is timed; its start-up is reported separately. The per-task overhead of
Dask is (1-worker sweep - plain loop) / samples, and, less sensitive to other load,
the 1-worker sweep's wall time minus the time its worker spent inside ``run_sample``
(from Dask's task stream), per task; the cost of a no-op task is reported beside it.
The target is a speedup of at least 1.7 from 1 to 2 workers on a 2-core machine.
Figures are the best of ``--repeats`` runs (the least disturbed by other processes).
Usage::

    .venv/bin/python benchmarks/bench_sweep.py [--samples 64] [--repeats 3]
"""

from __future__ import annotations

import argparse
import os

# One BLAS thread in this process and in the two spawned ones (they inherit it), set
# before numpy loads, as the sweep's Dask workers get it (distributed.nanny.pre-spawn-
# environ): otherwise the baselines run with OpenBLAS's thread per core, two processes
# on two cores contend, and the ceiling and the loop read differently from the sweep.
for _name in ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ.setdefault(_name, "1")

import sys  # noqa: E402
import tempfile  # noqa: E402
import time  # noqa: E402
from pathlib import Path  # noqa: E402

from ptlum.experiments.paper import paper_config  # noqa: E402
from ptlum.experiments.sweeps.config import sweep_from_dict  # noqa: E402
from ptlum.experiments.sweeps.runner import run_sweep, sweep_client  # noqa: E402
from ptlum.experiments.sweeps.sample import make_job, plan_for, run_sample  # noqa: E402
from ptlum.fmu import ensure_fmu  # noqa: E402

TARGET_SPEEDUP = 1.7


def make_sweep(samples: int):
    return sweep_from_dict({
        "name": "bench_sweep", "base": str(paper_config("sim1_pp")),
        "samples": samples, "seed": 0, "implementation": "fmu-cs",
        "vary": {"plant.m1": {"relative": 0.1}, "plant.m2": {"relative": 0.1}}})


def _noop(x):
    return x


def time_loop(sweep, job, repeats: int) -> float:
    samples = [sweep.draw(i) for i in range(sweep.samples)]
    run_sample(samples[0], job)        # warm: imports, FMU file, parsed config and plan
    walls = []
    for _ in range(repeats):
        start = time.perf_counter()
        for sample in samples:
            run_sample(sample, job)
        walls.append(time.perf_counter() - start)
    return min(walls)


def _loop_chunk(job, samples) -> float:
    run_sample(samples[0], job)          # warm this process
    start = time.perf_counter()
    for sample in samples:
        run_sample(sample, job)
    return time.perf_counter() - start


def time_two_plain_processes(sweep, job) -> float:
    """Two processes, each looping over half the samples: this machine's parallel ceiling
    right now (other users' load included), without Dask."""
    import multiprocessing
    from concurrent.futures import ProcessPoolExecutor

    samples = [sweep.draw(i) for i in range(sweep.samples)]
    with ProcessPoolExecutor(2, mp_context=multiprocessing.get_context("spawn")) as pool:
        return max(pool.map(_loop_chunk, [job] * 2, [samples[0::2], samples[1::2]]))


def time_cluster(sweep, job, workers: int, repeats: int) -> dict:
    from distributed import get_task_stream, wait

    started = time.perf_counter()
    with sweep_client(workers=workers) as client:
        startup = time.perf_counter() - started
        client.run(run_sample, sweep.draw(0), job)     # warm every worker
        walls, computing = [], []
        for _ in range(repeats):
            with tempfile.TemporaryDirectory(prefix="bench-sweep-") as folder:
                with get_task_stream(client) as stream:
                    start = time.perf_counter()
                    outcome = run_sweep(sweep, Path(folder) / "out", client=client)
                    walls.append(time.perf_counter() - start)
            assert len(outcome.rows) == sweep.samples
            # Seconds the workers spent inside run_sample (the rest is Dask and the driver).
            computing.append(sum(part["stop"] - part["start"] for task in stream.data
                                 if str(task["key"]).startswith("ptlum-sample-")
                                 for part in task["startstops"] if part["action"] == "compute"))
        noop = []
        for _ in range(repeats):
            start = time.perf_counter()
            wait([client.submit(_noop, i, pure=False) for i in range(sweep.samples)])
            noop.append((time.perf_counter() - start) / sweep.samples)
    best = min(range(repeats), key=walls.__getitem__)
    return {"startup": startup, "wall": walls[best], "computing": computing[best],
            "noop": min(noop)}


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--samples", type=int, default=64)
    parser.add_argument("--repeats", type=int, default=3)
    args = parser.parse_args(argv)
    sweep = make_sweep(args.samples)
    job = make_job(sweep, plan_for(sweep.base), ensure_fmu().read_bytes())
    load_before = os.getloadavg()[0]
    loop = time_loop(sweep, job, args.repeats)
    ceiling = loop / time_two_plain_processes(sweep, job)
    one = time_cluster(sweep, job, 1, args.repeats)
    two = time_cluster(sweep, job, 2, args.repeats)
    n = args.samples
    speedup = one["wall"] / two["wall"]
    print(f"sweep: {n} samples of sim1_pp, fmu-cs, 5 s runs, no logs; best of "
          f"{args.repeats}; {os.cpu_count()} cores, load average {load_before:.2f} before, "
          f"{os.getloadavg()[0]:.2f} after")
    print()
    print("| how | wall (s) | samples/s | ms per sample | cluster start-up (s) |")
    print("|---|---|---|---|---|")
    print(f"| plain loop, this process | {loop:.2f} | {n / loop:.1f} | {1e3 * loop / n:.1f} "
          f"| - |")
    for label, figures in (("1 worker", one), ("2 workers", two)):
        print(f"| Dask LocalCluster, {label} | {figures['wall']:.2f} | "
              f"{n / figures['wall']:.1f} | {1e3 * figures['wall'] / n:.1f} | "
              f"{figures['startup']:.2f} |")
    print()
    print(f"speedup 1 -> 2 workers: {speedup:.2f} (target >= {TARGET_SPEEDUP}: "
          f"{'met' if speedup >= TARGET_SPEEDUP else 'NOT met'}); two plain processes "
          f"without Dask reach {ceiling:.2f} over the loop on this machine now")
    idle = (one["wall"] - one["computing"]) / n
    print(f"Dask overhead per task: (1-worker sweep - loop) / {n} = "
          f"{1e3 * (one['wall'] - loop) / n:.1f} ms "
          f"({100 * (one['wall'] - loop) / loop:.1f} % of the loop); the 1-worker sweep's "
          f"time outside run_sample per task = {1e3 * idle:.1f} ms; no-op task "
          f"(64 in flight) {1e3 * one['noop']:.2f} ms (1 worker), "
          f"{1e3 * two['noop']:.2f} ms (2 workers)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
