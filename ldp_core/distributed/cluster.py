"""A Ray session for the engine: a private local cluster on 127.0.0.1, or an existing one.

``ray_session(address=None, cpus=None)`` is a context manager that yields the ``ray`` module:

* a session already open in this process (``ray.is_initialized()``: a test fixture, a
  notebook) is used as it is and left open;
* with ``address`` (``host:port`` of a ``ray start --head`` or KubeRay head, or ``auto``) it
  joins that cluster, and only disconnects at the end;
* otherwise it starts a local cluster for this run and shuts it down at the end: every Ray
  server listens on 127.0.0.1 only (Ray's single-machine mode,
  ``RAY_ENABLE_WINDOWS_OR_OSX_CLUSTER=0``, with ``_node_ip_address="127.0.0.1"``), no
  dashboard, usage statistics off (``RAY_USAGE_STATS_ENABLED=0``), its session files in a
  temporary folder that is removed afterwards, a fresh random token for Ray's token
  authentication held in the environment (nothing is written into the home folder), and
  ``cpus`` CPUs (default: all of this machine's).

The local settings must be in the environment before Ray is imported; if this process
imported Ray earlier in cluster mode, starting a local cluster is refused (``LDPError``)
rather than binding to every interface.
"""

from __future__ import annotations

import logging
import os
import secrets
import shutil
import sys
import tempfile
from contextlib import contextmanager

from ..errors import LDPError

#: Environment of a private local cluster (module docstring).
LOCAL_ENV = {
    "RAY_USAGE_STATS_ENABLED": "0",
    "RAY_ENABLE_WINDOWS_OR_OSX_CLUSTER": "0",
    "RAY_AUTH_MODE": "token",
}
INSTALL_HINT = "the ray engine needs Ray: pip install -e '.[ray]'"


def _import_ray():
    try:
        import ray
    except ImportError:
        raise LDPError(INSTALL_HINT) from None
    return ray


@contextmanager
def _environment(values: dict):
    """Set (None: unset) environment variables for the duration, then restore them."""
    saved = {k: os.environ.get(k) for k in values}
    for k, v in values.items():
        if v is None:
            os.environ.pop(k, None)
        else:
            os.environ[k] = v
    try:
        yield
    finally:
        for k, v in saved.items():
            if v is None:
                os.environ.pop(k, None)
            else:
                os.environ[k] = v


def local_environment() -> dict:
    """The variables set while a private local cluster runs (a new token each time; no
    ``RAY_ADDRESS``, which would make Ray join that cluster instead)."""
    return {**LOCAL_ENV, "RAY_AUTH_TOKEN": secrets.token_hex(32), "RAY_ADDRESS": None}


def _check_loopback(ray) -> None:
    from ray._private import ray_constants

    if ray_constants.ENABLE_RAY_CLUSTER:
        raise LDPError(
            "ray was imported before the engine could restrict a local cluster to 127.0.0.1; "
            "set RAY_ENABLE_WINDOWS_OR_OSX_CLUSTER=0 before importing ray, or pass --address"
        )


@contextmanager
def ray_session(address: str | None = None, cpus: int | None = None):
    """Yield the ``ray`` module connected to a cluster (see the module docstring)."""
    if cpus is not None and (isinstance(cpus, bool) or not isinstance(cpus, int) or cpus < 1):
        raise LDPError(f"--ray-cpus must be an integer >= 1, got {cpus!r}")
    if "ray" in sys.modules and sys.modules["ray"].is_initialized():
        yield sys.modules["ray"]
        return
    if address is not None:
        ray = _import_ray()
        try:
            ray.init(address=address, log_to_driver=False, logging_level=logging.WARNING)
        except (ConnectionError, RuntimeError, ValueError) as exc:
            raise LDPError(f"--address {address}: cannot join the Ray cluster: {exc}") from None
        try:
            yield ray
        finally:
            ray.shutdown()
        return
    with _environment(local_environment()):
        ray = _import_ray()
        _check_loopback(ray)
        temp = tempfile.mkdtemp(prefix="ldp_ray_")
        try:
            ray.init(
                num_cpus=cpus or os.cpu_count() or 1,
                include_dashboard=False,
                _node_ip_address="127.0.0.1",
                _temp_dir=temp,
                log_to_driver=False,
                logging_level=logging.WARNING,
            )
            try:
                yield ray
            finally:
                ray.shutdown()
        finally:
            shutil.rmtree(temp, ignore_errors=True)
