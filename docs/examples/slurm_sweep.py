"""Run a sweep on a Slurm cluster with dask-jobqueue: one single-threaded worker per Slurm job.

    pip install dask-jobqueue
    python docs/examples/slurm_sweep.py configs/sweeps/fig4_oei.yaml --store /shared/hv/fig4.zarr --jobs 32

Run it on a login node (or inside an allocation): the client, which is the store's only writer, runs here, so
the store needs to be on a filesystem this node sees; the workers only need the installed package. Edit the
SLURMCluster arguments (queue, account, walltime, interface) to your site's.
"""

from __future__ import annotations

import argparse

from dask_jobqueue import SLURMCluster
from distributed import Client

from pipeline.sweep.cluster import THREAD_ENV
from pipeline.sweep.run import plan_sweep, run_sweep


def cluster(jobs: int, queue: str | None, account: str | None, walltime: str) -> SLURMCluster:
    c = SLURMCluster(
        cores=1, processes=1, memory="2GB",  # one solve per worker; a solver is ~100 MB resident at N = 41
        queue=queue, account=account, walltime=walltime,
        job_script_prologue=[f"export {k}={v}" for k, v in THREAD_ENV.items()],
    )
    c.scale(jobs=jobs)
    return c


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("spec")
    ap.add_argument("--store", required=True)
    ap.add_argument("--jobs", type=int, default=16)
    ap.add_argument("--queue")
    ap.add_argument("--account")
    ap.add_argument("--walltime", default="02:00:00")
    ap.add_argument("--print-job-script", action="store_true", help="print the sbatch script and exit")
    args = ap.parse_args()
    grid = plan_sweep(args.spec, args.store)  # validate before asking Slurm for anything
    slurm = cluster(0 if args.print_job_script else args.jobs, args.queue, args.account, args.walltime)
    if args.print_job_script:
        print(slurm.job_script())
        return
    with slurm, Client(slurm) as client:
        print(f"dashboard: {client.dashboard_link}")
        client.wait_for_workers(1)
        print(run_sweep(args.spec, args.store, client, grid=grid).text())


if __name__ == "__main__":
    main()
