"""A real local Ray cluster for the session: 127.0.0.1 only, 2 CPUs, started through the
engine's own ``ray_session`` (the path ``ldp predict --engine ray`` takes without
``--address``) and shut down at the end. Tests that use it skip when Ray is not installed
(the ``ray`` extra)."""

from __future__ import annotations

import importlib.util

import pytest
from ray_support import listening_sockets


@pytest.fixture(scope="session")
def ray_cluster():
    """(ray module, listening sockets before the cluster started)."""
    if importlib.util.find_spec("ray") is None:
        pytest.skip("ray is not installed (pip install -e '.[ray]')")
    from ldp_core.distributed.cluster import ray_session

    before = listening_sockets()
    with ray_session(cpus=2) as ray:
        assert ray.cluster_resources().get("CPU") == 2.0
        yield ray, before
    assert not ray.is_initialized()
