"""Reaching the Ray cluster of `--ray.address` and checking, before any episode runs, that every node
can run them: the packages this run imports, the same versions as here, and the work folder in sight."""

from __future__ import annotations

import logging
import socket
import uuid
from pathlib import Path

from lerobot_juicer.datagen.dataset import ray_probe
from lerobot_juicer.errors import UserError

logger = logging.getLogger(__name__)

# Importable module → the distribution that installs it, for the fix the error names.
DISTRIBUTIONS = {"lerobot_juicer": "lerobot_policy_juicer", "lerobot": "lerobot", "mujoco": "mujoco"}
PROBE_TIMEOUT_S = 120.0
CONNECT_TIMEOUT_S = 5.0


class RayUnavailableError(UserError):
    """Ray is not installed here, or no cluster answers at `--ray.address`."""


class RayNodeError(UserError):
    """A node of the cluster cannot run this generation's episodes."""


def import_ray():
    try:
        import ray
    except ImportError:
        raise RayUnavailableError(
            "--ray.address needs Ray: pip install 'lerobot_policy_juicer[ray]'"
        ) from None
    return ray


def _unreachable(address: str, why: object) -> RayUnavailableError:
    return RayUnavailableError(
        f"no Ray cluster answers at --ray.address={address} ({why}); start one with `ray start --head` "
        "and pass the address it prints, or --ray.address=auto on one of its nodes"
    )


def check_reachable(address: str) -> None:
    """Raise one line if Ray is missing, `address` is malformed or nothing listens there (no Ray call)."""
    import_ray()
    if address != "auto" and not address.startswith("ray://"):
        host, _, port = address.rpartition(":")
        if not host or not port.isdigit():
            raise RayUnavailableError(
                f"--ray.address={address} is not host:port (e.g. 127.0.0.1:6379) nor auto"
            )
        try:  # Ray itself retries an unreachable address for a minute before it says so
            socket.create_connection((host, int(port)), timeout=CONNECT_TIMEOUT_S).close()
        except OSError as e:
            raise _unreachable(address, e) from None


def connect(address: str) -> bool:
    """Connect this process to the cluster at `address`; False if it already was (then it stays so)."""
    ray = import_ray()
    if ray.is_initialized():
        return False
    check_reachable(address)
    try:
        ray.init(address=address, log_to_driver=False, logging_level=logging.WARNING)
    except ConnectionError as e:
        raise _unreachable(address, str(e).splitlines()[0] if str(e) else type(e).__name__) from None
    return True


def required_modules(producer) -> list[str]:
    """Top-level modules a worker imports for this run: ours, LeRobot, MuJoCo and the producer's own,
    unless the producer is sent by value (defined in `__main__` or a module registered by value)."""
    import ray

    module = getattr(producer, "__module__", None) or type(producer).__module__
    by_value = module == "__main__" or module in ray.cloudpickle.list_registry_pickle_by_value()
    return list(dict.fromkeys([*DISTRIBUTIONS, *([] if by_value else [module.split(".")[0]])]))


def check_nodes(modules: list[str], work_path: Path) -> int:
    """Ask every live node with CPUs to import-check `modules`, compare its package versions with this
    process's and look for a file just written in `work_path`; raise `RayNodeError` naming the first
    node that fails. Returns the number of nodes checked."""
    from importlib.metadata import PackageNotFoundError, version

    ray = import_ray()
    from ray.util.scheduling_strategies import NodeAffinitySchedulingStrategy

    ray.cloudpickle.register_pickle_by_value(ray_probe)  # a node without this package can still run it
    probe = ray.remote(num_cpus=0, max_retries=0)(ray_probe.probe_node)
    nodes = [n for n in ray.nodes() if n.get("Alive") and n.get("Resources", {}).get("CPU", 0) > 0]
    if not nodes:
        raise RayNodeError("the Ray cluster has no live node with CPUs to run episodes on")
    distributions = sorted(set(DISTRIBUTIONS.values()))
    marker = work_path / f".ray-probe-{uuid.uuid4().hex[:12]}"
    marker.write_text("a Ray node that sees this file shares the work folder\n")
    try:
        refs = {
            probe.options(scheduling_strategy=NodeAffinitySchedulingStrategy(n["NodeID"], soft=False)).remote(
                modules, distributions, str(marker)
            ): n
            for n in nodes
        }
        ready, late = ray.wait(list(refs), num_returns=len(refs), timeout=PROBE_TIMEOUT_S)
        if late:
            raise RayNodeError(
                f"Ray node {_name(refs[late[0]])} did not answer within {PROBE_TIMEOUT_S:.0f} s"
            )
        answers = {ref: ray.get(ref) for ref in ready}
    finally:
        marker.unlink(missing_ok=True)
    here = {}
    for d in distributions:
        try:
            here[d] = version(d)
        except PackageNotFoundError:
            here[d] = None
    for ref, answer in answers.items():
        _check_answer(_name(refs[ref], answer["host"]), answer, here, work_path)
    logger.info("Ray: %d node(s) checked, %s", len(nodes), ray.cluster_resources())
    return len(nodes)


def _check_answer(node: str, answer: dict, here: dict[str, str | None], work_path: Path) -> None:
    if answer["missing"]:
        packages = ", ".join(
            f"{m} (distribution {DISTRIBUTIONS[m]})" if m in DISTRIBUTIONS else m for m in answer["missing"]
        )
        raise RayNodeError(
            f"Ray node {node} cannot import {packages}; install on every node what this machine has "
            "(pip install 'lerobot_policy_juicer[ray]'); no episode was run"
        )
    differing = [f"{d} {v} there, {here[d]} here" for d, v in answer["versions"].items() if v != here.get(d)]
    if differing:
        raise RayNodeError(
            f"Ray node {node} has other versions ({'; '.join(differing)}): the same seed would not give "
            "the same episodes; install the same versions on every node"
        )
    if not answer["sees_work"]:
        raise RayNodeError(
            f"Ray node {node} does not see the work folder {work_path}: every node writes its episodes "
            "there, so put --dataset.root on storage all nodes mount at the same path"
        )


def _name(node: dict, host: str | None = None) -> str:
    return f"{node.get('NodeManagerAddress', '?')} ({host or node.get('NodeManagerHostname', '?')}, id {node['NodeID'][:8]})"
