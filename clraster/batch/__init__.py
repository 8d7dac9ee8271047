"""Batch rendering of many frames on dask.distributed (`clraster batch`).

jobs.py reads jobs files into plain records; engine.py runs their frames on a cluster.
Needs the `batch` extra: pip install "clraster[batch]".
"""

from .jobs import Job, load_jobs

__all__ = ["Job", "load_jobs", "run"]


def run(jobs, out, client=None, **options):
    """clraster.batch.engine.run: jobs (a jobs file's path or load_jobs' records)
    rendered into the folder `out` (see engine.run for the options)."""
    from . import engine

    if not isinstance(jobs, tuple | list):
        jobs = load_jobs(jobs)
    return engine.run(tuple(jobs), out, client, **options)
