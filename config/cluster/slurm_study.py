"""
Run a flexarm study on a SLURM cluster through dask-jobqueue (an example to adapt).

Each SLURM job is one Dask worker process with one thread (a run is single-threaded), on a
node where the flexarm environment exists at the same path (shared storage: the repository
and its ``.venv``). The study's runs are tasks on those workers; results are written under
``--output``, which must be on storage the nodes share (bags of ROS runs go there too).

    pip install dask-jobqueue==0.9.0        # once, into the flexarm venv
    python config/cluster/slurm_study.py flywheel --jobs 16 --output /shared/results/s2 \\
        --queue compute --account mylab --walltime 01:00:00

The same with a scheduler you run yourself: start ``dask scheduler`` on one machine and
``dask worker tcp://HOST:8786 --nthreads 1`` on each, then
``flexarm study flywheel --cluster tcp://HOST:8786`` (``docs/cluster.md``).
"""

import argparse
import os
import sys

REPO = os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))


def main(argv=None):
    """Start the SLURM workers, run the study, stop the workers."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[1])
    parser.add_argument('study', help='flexible-arm, flywheel, cmm or arm6')
    parser.add_argument('--output', required=True, help='results folder on shared storage')
    parser.add_argument('--jobs', type=int, default=8, help='SLURM jobs = Dask workers')
    parser.add_argument('--queue', default=None, help='SLURM partition (#SBATCH -p)')
    parser.add_argument('--account', default=None, help='SLURM account (#SBATCH -A)')
    parser.add_argument('--walltime', default='01:00:00')
    parser.add_argument('--memory', default='4GB', help='memory per worker job')
    parser.add_argument('--plain', action='store_true', help='plain-loop runs (no ROS)')
    parser.add_argument('--resume', action='store_true')
    args = parser.parse_args(argv)

    from dask_jobqueue import SLURMCluster
    from distributed import Client
    from flexarm_control.experiments.study import run_study

    cluster = SLURMCluster(
        cores=1, processes=1, memory=args.memory, walltime=args.walltime,
        queue=args.queue, account=args.account,
        # Each job sources the flexarm environment before its worker starts.
        job_script_prologue=[f'source {REPO}/scripts/setup_env.sh'],
        worker_extra_args=['--nthreads', '1'])
    cluster.scale(jobs=args.jobs)
    try:
        with Client(cluster) as client:
            client.wait_for_workers(1)
            result = run_study(args.study, args.output, through_ros=not args.plain,
                               cluster=client, progress=print, resume=args.resume)
    finally:
        cluster.close()
    for failure in result.failures:
        print(f'run failed: {failure}', file=sys.stderr)
    print(f'{len(result.rows)} runs ({len(result.resumed)} resumed, '
          f'{len(result.failures)} failed); results in {args.output}')
    return 1 if result.failures else 0


if __name__ == '__main__':
    sys.exit(main())
