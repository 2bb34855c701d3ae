"""A sweep on Slurm from Python: what `hv sweep SPEC --store S --slurm` does, for a script of your own.

    python docs/examples/slurm_sweep.py configs/sweeps/fig4_oei.yaml --store /shared/hv/fig4.zarr --jobs 32 \\
        --slurm-option partition=normal --slurm-option account=myproj --slurm-option time=02:00:00 \\
        --listen LOGIN_NODE_ADDRESS
    python docs/examples/slurm_sweep.py configs/sweeps/fig4_oei.yaml --store /tmp/x.zarr --print-job-script

Run it on a login node (or inside an allocation): the scheduler and the client, the store's only writer, run
here, so the store needs to be on a filesystem this node sees; the jobs need only the same installation of the
package. pipeline.sweep.slurm builds the SLURMCluster (one single-threaded worker per job, OMP_NUM_THREADS=1 in
the job script, lost jobs replaced); site settings can also live in dask-jobqueue's own configuration
(~/.config/dask/jobqueue.yaml, section jobqueue.slurm), which --slurm-option overrides (docs/clusters.md).
"""

from __future__ import annotations

import argparse

from pipeline.sweep.cluster import connect
from pipeline.sweep.run import plan_sweep, run_sweep
from pipeline.sweep.slurm import SlurmOptions, job_script, parse_slurm_option


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("spec")
    ap.add_argument("--store", required=True)
    ap.add_argument("--jobs", type=int, default=16, help="Slurm jobs, one worker each")
    ap.add_argument("--slurm-option", action="append", default=[], metavar="KEY=VALUE", help="an sbatch option")
    ap.add_argument("--listen", help="the address the workers reach this node at (default 127.0.0.1)")
    ap.add_argument("--print-job-script", action="store_true", help="print the sbatch script and exit")
    args = ap.parse_args()
    grid = plan_sweep(args.spec, args.store)  # validate before asking Slurm for anything
    options = SlurmOptions(jobs=args.jobs, options=tuple(map(parse_slurm_option, args.slurm_option)),
                           listen=args.listen)
    if args.print_job_script:
        print(job_script(options))
        return
    with connect(dashboard_address="127.0.0.1:8787", slurm=options) as client:
        print(f"dashboard: {client.dashboard_link}")
        print(run_sweep(args.spec, args.store, client, grid=grid).text())


if __name__ == "__main__":
    main()
