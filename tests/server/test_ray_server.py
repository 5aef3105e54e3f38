"""The server on Ray: the start-up probe, the security of the local cluster, the flags, and
a job through the API on the Ray executor."""

from __future__ import annotations

import argparse
import ipaddress
import os
import subprocess
import sys
import time
import urllib.request
from pathlib import Path

import pytest

from dexforce_core.errors import ConfigError
from server.cli import add_server_arguments, settings_from_args
from server.cluster_probe import code_fingerprint, probe_nodes, problems

DASHBOARD_PORT = 8265


def test_the_probe_sees_every_node_and_leaves_no_file(ray_cluster, data_dir: Path) -> None:
    reports = probe_nodes(data_dir)
    assert len(reports) == 1  # the session's local cluster: one node
    (report,) = reports.values()
    assert report["code"] == code_fingerprint() and report["seen"]
    assert not list(data_dir.glob(".dexforce-probe-*"))


def test_the_probe_names_nodes_without_the_data_dir_or_with_other_code() -> None:
    reports = {
        "a" * 56: {"host": "head", "seen": "n0nce", "code": "0.1.0+abc"},
        "b" * 56: {"host": "gpu-1", "seen": None, "code": "0.1.0+abc"},
        "c" * 56: {"host": "gpu-2", "seen": "n0nce", "code": "0.1.0+old"},
    }
    found = problems(reports, "n0nce", "0.1.0+abc", Path("/data/recordings"))
    assert len(found) == 2
    assert "(gpu-1) cannot see the data dir /data/recordings" in found[0]
    assert "(gpu-2) runs DexForce 0.1.0+old, this server 0.1.0+abc" in found[1]
    assert problems(dict(list(reports.items())[:1]), "n0nce", "0.1.0+abc", Path("/d")) == []


def test_no_ray_port_listens_beyond_loopback_and_no_dashboard_runs(ray_cluster) -> None:
    family = _descendants(os.getpid()) | {os.getpid()}
    owned = {inode: pid for pid in family for inode in _socket_inodes(pid)}
    listening = [(ip, port, owned[inode]) for ip, port, inode in _listeners() if inode in owned]
    names = {pid: _name(pid) for _, _, pid in listening}
    assert {"gcs_server", "raylet"} <= set(names.values()), names  # the check sees Ray
    outside = [(str(ip), port, names[pid]) for ip, port, pid in listening if not ip.is_loopback]
    assert outside == [], f"Ray listens beyond loopback: {outside}"
    assert DASHBOARD_PORT not in {port for _, port, _ in listening}
    # Ray's API-server process may run, with the usage-stats module only: no web UI, no
    # job API; and nothing answers HTTP on the dashboard's port.
    for pid in (p for p in family if "dashboard.py" in _cmdline(p)):
        assert "--disable-frontend" in _cmdline(pid)
        assert "--modules-to-load=UsageStatsHead" in _cmdline(pid)
    with pytest.raises(OSError):
        urllib.request.urlopen(f"http://127.0.0.1:{DASHBOARD_PORT}/api/jobs/", timeout=5)


def test_token_auth_refuses_clients_without_the_clusters_token(ray_cluster) -> None:
    import ray

    address = ray.get_runtime_context().gcs_address
    code = f"import ray; ray.init(address={address!r}); print('connected')"
    env = {**os.environ, "RAY_AUTH_TOKEN": "0" * 64}
    wrong = subprocess.run([sys.executable, "-c", code], env=env, capture_output=True,
                           text=True, timeout=120)  # fmt: skip
    assert wrong.returncode != 0 and "AuthenticationError" in wrong.stderr
    env = {k: v for k, v in os.environ.items() if k != "RAY_AUTH_TOKEN"}
    env["RAY_AUTH_MODE"] = "disabled"  # a client that does not even try
    bare = subprocess.run([sys.executable, "-c", code], env=env, capture_output=True,
                          text=True, timeout=120)  # fmt: skip
    assert bare.returncode != 0 and "connected" not in bare.stdout
    right = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                           timeout=120)  # fmt: skip
    assert right.returncode == 0 and "connected" in right.stdout, right.stderr


def test_serve_flags_choose_the_executor_and_check_the_address() -> None:
    parser = argparse.ArgumentParser()
    add_server_arguments(parser)
    s = settings_from_args(
        parser.parse_args(["--executor", "ray", "--ray-address", "10.0.0.5:6379"])
    )
    assert (s.executor, s.ray_address) == ("ray", "10.0.0.5:6379")
    assert settings_from_args(parser.parse_args([])).executor == "local"
    with pytest.raises(ConfigError, match="HOST:PORT"):
        settings_from_args(parser.parse_args(["--executor", "ray", "--ray-address", "a b"]))
    with pytest.raises(ConfigError, match="needs the ray executor"):
        settings_from_args(parser.parse_args(["--ray-address", "auto"]))
    with pytest.raises(SystemExit):
        parser.parse_args(["--executor", "dask"])


def test_jobs_through_the_api_run_on_ray_and_take_no_code(
    ray_cluster, client_factory, data_dir: Path
) -> None:
    client = client_factory(executor="ray")  # build_services makes a probed RayExecutor
    services = client.app.state.services
    assert type(services.jobs._executor).__name__ == "RayExecutor"
    r = client.post("/api/jobs", json={"kind": "collect", "params": {"task": "slide_cube"}})
    assert r.status_code == 202, r.text
    job = _wait(client, r.json()["id"])
    assert job["state"] == "succeeded", job["message"]
    (demo,) = job["result"]["outputs"]["recordings"]
    params = {"task": "slide_cube", "label": "success", "images": False}
    job = _wait(
        client, client.post("/api/jobs", json={"kind": "replay", "params": params}).json()["id"]
    )
    assert job["state"] == "succeeded", job["message"]
    assert job["result"]["n"] == 1 and job["result"]["replays"][0]["source"] == demo["path"]
    # Ray only ever gets a registered function and validated values: nothing else passes.
    for body in (
        {"kind": "collect", "params": {"task": "slide_cube", "runtime_env": {"pip": ["x"]}}},
        {"kind": "collect", "params": {"task": "slide_cube", "entrypoint": "rm -rf /"}},
        {"kind": "os:system", "params": {}},
    ):
        assert client.post("/api/jobs", json=body).status_code == 422


def _wait(client, job_id: str, timeout: float = 180) -> dict:
    deadline = time.monotonic() + timeout
    while (job := client.get(f"/api/jobs/{job_id}").json())["state"] in ("queued", "running"):
        assert time.monotonic() < deadline, job
        time.sleep(0.1)
    return job


# -- reading the kernel's socket table (/proc/net/tcp{,6}) -------------------------------


def _listeners() -> list[tuple[ipaddress.IPv4Address | ipaddress.IPv6Address, int, int]]:
    """(address, port, socket inode) of every listening TCP socket."""
    out = []
    for table in ("/proc/net/tcp", "/proc/net/tcp6"):
        for line in Path(table).read_text().splitlines()[1:]:
            fields = line.split()
            if fields[3] != "0A":  # TCP_LISTEN
                continue
            ip_hex, port_hex = fields[1].split(":")
            raw = bytes.fromhex(ip_hex)
            # the kernel prints each 32-bit word in host (little-endian) order
            raw = b"".join(raw[i : i + 4][::-1] for i in range(0, len(raw), 4))
            ip = ipaddress.ip_address(raw)
            if isinstance(ip, ipaddress.IPv6Address) and ip.ipv4_mapped:
                ip = ip.ipv4_mapped
            out.append((ip, int(port_hex, 16), int(fields[9])))
    return out


def _socket_inodes(pid: int) -> set[int]:
    inodes = set()
    try:
        for fd in Path(f"/proc/{pid}/fd").iterdir():
            target = os.readlink(fd)
            if target.startswith("socket:["):
                inodes.add(int(target[8:-1]))
    except OSError:
        pass  # it exited, or is not ours to read
    return inodes


def _descendants(root: int) -> set[int]:
    children: dict[int, list[int]] = {}
    for stat in Path("/proc").glob("[0-9]*/stat"):
        try:
            pid, ppid = int(stat.parent.name), int(stat.read_text().rsplit(")", 1)[1].split()[1])
        except (OSError, ValueError, IndexError):
            continue
        children.setdefault(ppid, []).append(pid)
    found, todo = set(), [root]
    while todo:
        for child in children.get(todo.pop(), []):
            if child not in found:
                found.add(child)
                todo.append(child)
    return found


def _name(pid: int) -> str:
    try:
        return Path(f"/proc/{pid}/comm").read_text().strip()
    except OSError:
        return "?"


def _cmdline(pid: int) -> str:
    try:
        return Path(f"/proc/{pid}/cmdline").read_bytes().replace(b"\0", b" ").decode()
    except OSError:
        return ""
