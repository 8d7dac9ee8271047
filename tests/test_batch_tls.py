"""The cluster without an open door: the TLS recipe of docs/batch.md run on this machine
(a scheduler and a worker with generated certificates, a batch through them), clients
without the certificates refused, plain TCP refused off loopback, the local cluster on
loopback (and on TLS with temporary credentials)."""

from __future__ import annotations

import json
import os
import re
import socket
import ssl
import subprocess
import sys
import time
from pathlib import Path

import pytest

from clraster.batch import engine, load_jobs, security
from clraster.batch.security import ClusterCredentials, check_scheduler, is_loopback
from clraster.cli import main

distributed = pytest.importorskip("distributed")  # the `batch` extra; dev installs it

ROOT = Path(__file__).resolve().parents[1]
SPOT = ROOT / "configs" / "scenes" / "spot.toml"
BIN = Path(sys.executable).parent  # dask and clraster, as the recipe calls them
JOBS = f"""
[[jobs]]
name = "spot"
scene = "{SPOT}"
resolution = [32, 24]
orbit = {{ views = 2 }}
"""


def recipe() -> list[str]:
    """The command lines of docs/batch.md's 'A cluster over TLS' block."""
    text = (ROOT / "docs" / "batch.md").read_text().split("### A cluster over TLS", 1)[1]
    block = re.search(r"```sh\n(.*?)\n```", text, re.S).group(1)
    return [line for line in block.splitlines() if line and not line.startswith("#")]


def recipe_line(start: str) -> str:
    (line,) = [line for line in recipe() if line.startswith(start)]
    return line


def shell(command: str, cwd: Path, **kwargs) -> subprocess.Popen:
    env = {**os.environ, "PATH": f"{BIN}{os.pathsep}{os.environ['PATH']}"}
    return subprocess.Popen(["bash", "-c", command], cwd=cwd, env=env, **kwargs)


def certificates(folder: Path) -> Path:
    """The recipe's openssl and chmod lines, as written, in `folder`."""
    folder.mkdir()
    for line in recipe():
        if line.startswith(("openssl ", "chmod ")):
            assert shell(line, folder, stdout=subprocess.DEVNULL,
                         stderr=subprocess.DEVNULL).wait() == 0, line
    return folder


@pytest.fixture(scope="module")
def pki(tmp_path_factory) -> Path:
    return certificates(tmp_path_factory.mktemp("tls") / "cluster")


def free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


@pytest.fixture(scope="module")
def tls_scheduler(pki):
    """The recipe's scheduler and worker lines on 127.0.0.1 (one worker process, no
    dashboards); yields the scheduler's address."""
    port = free_port()
    address = f"tls://127.0.0.1:{port}"
    scheduler = recipe_line("dask scheduler").replace(
        "--port 8786", f"--port {port} --host 127.0.0.1 --no-dashboard")
    worker = recipe_line("POCL_MAX_PTHREAD_COUNT=1 dask worker").replace(
        "tls://head:8786", address).replace("$(nproc)", "1") + \
        " --host 127.0.0.1 --no-dashboard"
    procs = [shell(scheduler, pki, stderr=subprocess.DEVNULL)]
    try:
        security = distributed.Security(
            tls_ca_file=str(pki / "ca.pem"), tls_client_cert=str(pki / "cluster.pem"),
            tls_client_key=str(pki / "cluster.key"), require_encryption=True)
        client = None
        for _ in range(60):  # the scheduler's start: up to 30 s
            try:
                client = distributed.Client(address, security=security, timeout="2s")
                break
            except OSError:
                time.sleep(0.5)
        assert client is not None, "the recipe's scheduler did not start"
        procs.append(shell(worker, pki, stderr=subprocess.DEVNULL))
        client.wait_for_workers(1, timeout=60)
        client.close()
        yield address
    finally:
        for proc in procs:
            proc.terminate()
        for proc in procs:
            proc.wait(30)


def test_a_batch_runs_through_the_recipes_tls_cluster(pki, tls_scheduler, tmp_path):
    (tmp_path / "jobs.toml").write_text(JOBS)
    line = recipe_line("clraster batch").replace("tls://head:8786", tls_scheduler).replace(
        "jobs.toml", str(tmp_path / "jobs.toml")).replace(
        "/shared/renders", str(tmp_path / "renders")) + " --no-progress"
    done = shell(line, pki, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    out, err = done.communicate(timeout=300)
    assert done.returncode == 0, err
    assert "2 rendered" in out
    entries = [json.loads(x) for x in (tmp_path / "renders" / "manifest.jsonl").read_text()
               .splitlines()]
    assert [e["status"] for e in entries] == ["ok", "ok"]
    assert all(Path(e["path"]).is_file() for e in entries)


def test_a_client_without_the_clusters_certificate_is_refused(pki, tls_scheduler, tmp_path):
    # no TLS configuration: dask will not even try
    with pytest.raises((TypeError, OSError)):
        distributed.Client(tls_scheduler, timeout="3s")
    # TLS that trusts the cluster's CA (dask's client would not try without a
    # certificate; a raw socket does): with the cluster's certificate the scheduler
    # greets the client (dask's handshake), without one it ends the connection
    def first_byte(certificate: bool) -> bytes:
        context = ssl.create_default_context(cafile=str(pki / "ca.pem"))
        context.check_hostname = False  # dask names no host in its certificates
        if certificate:
            context.load_cert_chain(str(pki / "cluster.pem"), str(pki / "cluster.key"))
        host, port = tls_scheduler.removeprefix("tls://").split(":")
        with socket.create_connection((host, int(port)), timeout=10) as raw:
            try:
                with context.wrap_socket(raw) as tls:
                    return tls.recv(1)  # TLS 1.3: a refusal arrives here
            except (ssl.SSLError, ConnectionError):
                return b""

    assert first_byte(certificate=True) != b""
    assert first_byte(certificate=False) == b""
    # a certificate from another CA: the scheduler does not accept it
    other = certificates(tmp_path / "other")
    rogue = distributed.Security(
        tls_ca_file=str(other / "ca.pem"), tls_client_cert=str(other / "cluster.pem"),
        tls_client_key=str(other / "cluster.key"), require_encryption=True)
    with pytest.raises(OSError):
        distributed.Client(tls_scheduler, security=rogue, timeout="3s")


def test_the_cli_asks_for_certificates_for_a_tls_scheduler(tmp_path, capsys, monkeypatch):
    # dask's own configuration may name the files; here it names none
    monkeypatch.setenv("DASK_DISTRIBUTED__COMM__TLS__CA_FILE", "")
    (tmp_path / "jobs.toml").write_text(JOBS)
    code = main(["batch", str(tmp_path / "jobs.toml"), "--out", str(tmp_path / "out"),
                 "--scheduler", "tls://127.0.0.1:1"])
    assert code == 2
    assert "--tls-ca-file" in capsys.readouterr().err


@pytest.mark.parametrize("command", ["batch", "bench"])
def test_plain_tcp_to_another_machine_is_refused(tmp_path, capsys, command):
    (tmp_path / "jobs.toml").write_text(JOBS)
    args = [str(tmp_path / "jobs.toml"), "--out", str(tmp_path / "out")] \
        if command == "batch" else ["--out", str(tmp_path / "out")]
    # 192.0.2.0/24 is reserved for documentation: nothing answers there
    code = main([command, *args, "--scheduler", "tcp://192.0.2.7:8786"])
    err = capsys.readouterr().err
    assert code == 2
    assert "TLS" in err and "--insecure" in err and "run code on every worker" in err
    assert not (tmp_path / "out").exists()  # refused before anything was done


def test_the_address_rules():
    none = ClusterCredentials()
    assert check_scheduler("tcp://127.0.0.1:8786", none, False) == (None, None)
    assert check_scheduler("tcp://localhost:8786", none, False) == (None, None)
    assert check_scheduler("tcp://[::1]:8786", none, False) == (None, None)
    security, warning = check_scheduler("tcp://192.0.2.7:8786", none, True)
    assert security is None and "--insecure" in warning and "192.0.2.7" in warning
    with pytest.raises(ValueError, match="use tls://192.0.2.7:8786"):
        check_scheduler("tcp://192.0.2.7:8786", ClusterCredentials(ca_file="ca.pem"), True)
    with pytest.raises(ValueError, match="tls:// or tcp://"):
        check_scheduler("ucx://127.0.0.1:8786", none, False)
    assert is_loopback("127.0.0.2") and not is_loopback("192.0.2.7")
    assert not is_loopback("no-such-host.invalid")


def test_insecure_warns_on_every_run(tmp_path, capsys, monkeypatch):
    monkeypatch.setattr(security, "CONNECT_TIMEOUT", "1s")  # nothing answers there
    (tmp_path / "jobs.toml").write_text(JOBS)
    for _ in range(2):
        code = main(["batch", str(tmp_path / "jobs.toml"), "--out", str(tmp_path / "out"),
                     "--scheduler", "tcp://192.0.2.7:8786", "--insecure"])
        err = capsys.readouterr().err
        assert code == 2 and "cannot reach" in err
        assert "warning: --insecure" in err


@pytest.mark.parametrize("tls", [False, True])
def test_the_local_cluster_listens_on_loopback(tls, tmp_path):
    (tmp_path / "jobs.toml").write_text(JOBS)
    cluster = engine.local_cluster(1, 1, tls=tls)
    try:
        scheme = "tls" if tls else "tcp"
        addresses = [cluster.scheduler_address,
                     *cluster.scheduler_info["workers"]]
        assert all(a.startswith(f"{scheme}://127.0.0.1:") for a in addresses), addresses
        assert "127.0.0.1" in cluster.dashboard_link
        with distributed.Client(cluster) as client:
            summary = engine.run(load_jobs(tmp_path / "jobs.toml"), tmp_path / "out", client,
                                 progress=False)
        assert summary.ok and summary.rendered == 2
    finally:
        cluster.close()
