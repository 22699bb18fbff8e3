"""Sweeps scale out: run_sweeps on a Dask cluster gives the same table as the local run."""

import pandas as pd
import pytest

from rowlib.study.sweeps import VARIANTS, Sweep, run_sweeps

distributed = pytest.importorskip(
    "distributed", reason="dask.distributed is not installed (pip install dask distributed, see environment.txt)"
)


@pytest.fixture(scope="module")
def client():
    # one in-process worker thread: light on a shared machine, same code path as a real cluster
    with distributed.LocalCluster(n_workers=1, threads_per_worker=1, processes=False,
                                  dashboard_address=None) as cluster, distributed.Client(cluster) as c:
        yield c


def _small_sweeps():
    return [
        Sweep("maize", "weed_20", offsets_m=(-0.05, 0.0, 0.04), per_offset=2, seed=7, variants=VARIANTS),
        Sweep("soybean", "missing_40", offsets_m=(0.02,), per_offset=2, seed=7, variants=VARIANTS[4:]),
    ]


def test_dask_executor_gives_the_local_table(client):
    local = run_sweeps(_small_sweeps(), workers=1, cache_dir=None, progress=False)
    remote = run_sweeps(_small_sweeps(), executor=client.get_executor(), cache_dir=None, progress=False)
    assert len(local) == 3 * 2 * 7 + 1 * 2 * 3
    pd.testing.assert_frame_equal(remote, local)


def test_dask_executor_shares_the_cache(client, tmp_path):
    sweeps = _small_sweeps()[1:]
    first = run_sweeps(sweeps, executor=client.get_executor(), cache_dir=tmp_path, progress=False)
    assert len(list(tmp_path.glob("*.csv"))) == 1
    again = run_sweeps(sweeps, workers=1, cache_dir=tmp_path, progress=False)   # a cache hit, locally
    pd.testing.assert_frame_equal(again, first)
