"""A Ray cluster of one-CPU nodes on this machine's loopback address, for tests and benchmarks."""

from __future__ import annotations

import contextlib
import os
from collections.abc import Iterator

# Ray turns 127.0.0.1 into the address of the machine's first network interface unless this is off;
# with it off every node, the driver and the GCS all listen on loopback, reachable with no network.
_LOOPBACK_ENV = "RAY_ENABLE_WINDOWS_OR_OSX_CLUSTER"
LOOPBACK = "127.0.0.1"


@contextlib.contextmanager
def local_cluster(nodes: int = 2) -> Iterator:
    """A head node and `nodes - 1` worker nodes on 127.0.0.1, one CPU each; shut down on exit."""
    import ray._private.ray_constants as ray_constants
    from ray.cluster_utils import Cluster

    before_env, before_flag = os.environ.get(_LOOPBACK_ENV), ray_constants.ENABLE_RAY_CLUSTER
    os.environ[_LOOPBACK_ENV] = "0"  # read by the node processes Ray starts
    ray_constants.ENABLE_RAY_CLUSTER = False  # read by this process (Ray is imported already)
    cluster = Cluster(
        initialize_head=True,
        head_node_args={"num_cpus": 1, "include_dashboard": False, "node_ip_address": LOOPBACK},
    )
    try:
        for _ in range(nodes - 1):
            add_node(cluster)
        yield cluster
    finally:
        cluster.shutdown()
        ray_constants.ENABLE_RAY_CLUSTER = before_flag
        if before_env is None:
            os.environ.pop(_LOOPBACK_ENV, None)
        else:
            os.environ[_LOOPBACK_ENV] = before_env


def add_node(cluster) -> object:
    """One more one-CPU node on loopback (after a test removed one)."""
    return cluster.add_node(num_cpus=1, node_ip_address=LOOPBACK)
