"""Sweeps on a dask.distributed cluster (the optional ``dask`` extra)."""

import numpy as np
from distributed import Client, LocalCluster

from hill.chart import stability_chart
from hill.models import MathieuFactory
from hill.sweep import SerialExecutor


def test_dask_executor_gives_the_serial_chart():
    # The same grid through a LocalCluster's executor and in-process: every
    # array of the chart must be identical (same code, same inputs).
    q = np.linspace(0.2, 3.0, 8)
    a = np.linspace(-1.0, 6.0, 6)
    serial = stability_chart(MathieuFactory(), ("q", q), ("a", a), executor=SerialExecutor(), progress=False)
    with LocalCluster(n_workers=2, threads_per_worker=1, processes=True, dashboard_address=None) as cluster:
        with Client(cluster) as client:
            on_dask = stability_chart(MathieuFactory(), ("q", q), ("a", a), executor=client.get_executor(),
                                      progress=False)
    assert on_dask.same_as(serial)
    assert on_dask.stable.any() and (~on_dask.stable).any()
