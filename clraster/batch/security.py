"""How clraster reaches a dask cluster without leaving it open.

A dask client sends pickled functions that workers run as the user who started them, so
whoever can reach a scheduler's port can run any code on every worker. clraster
therefore connects only:

- over TLS (`tls://` addresses) with mutual certificate authentication: the scheduler
  and workers accept only peers holding a certificate signed by the cluster's CA, and
  clraster presents one (`--tls-ca-file`, `--tls-cert`, `--tls-key`, or dask's own
  configuration `distributed.comm.tls.*`);
- or over plain TCP to a loopback address (this machine's own processes);
- or over plain TCP elsewhere with `--insecure`, warned on every run, for a network the
  user trusts.

Its own local cluster listens on loopback only, with `--tls` on TLS with temporary
credentials (`distributed.Security.temporary()`).
"""

from __future__ import annotations

import ipaddress
import socket
import sys
from dataclasses import dataclass

from distributed import Security
from distributed.comm import parse_address, parse_host_port

INSECURE_WARNING = ("clraster: warning: --insecure: the scheduler at {address} is reached "
                    "over plain TCP; anyone who can reach its port can run code on every "
                    "worker. Use TLS (docs/batch.md, 'A cluster over TLS') unless every "
                    "machine on that network is trusted.")


# How long a connection to a scheduler may take before it is reported unreachable.
CONNECT_TIMEOUT = "10s"


@dataclass(frozen=True)
class ClusterCredentials:
    """The client's TLS files (None: not given; dask's configuration may give them)."""

    ca_file: str | None = None
    cert: str | None = None
    key: str | None = None

    def security(self) -> Security | None:
        """The client's Security: these files, else dask's configuration of them
        (distributed.comm.tls.ca-file, .client.cert, .client.key); None where neither
        names a CA."""
        given = {name: value for name, value in (("tls_ca_file", self.ca_file),
                                                 ("tls_client_cert", self.cert),
                                                 ("tls_client_key", self.key)) if value}
        security = Security(require_encryption=True, **given)
        if not security.tls_ca_file:
            return None
        return security


def is_loopback(host: str) -> bool:
    """Whether every address `host` names is this machine's loopback."""
    host = host.strip("[]")
    try:
        return ipaddress.ip_address(host).is_loopback
    except ValueError:
        pass
    try:
        infos = socket.getaddrinfo(host, None)
    except OSError:
        return False  # a name that does not resolve is not known to be this machine
    return bool(infos) and all(ipaddress.ip_address(info[4][0].split("%")[0]).is_loopback
                               for info in infos)


def check_scheduler(address: str, credentials: ClusterCredentials, insecure: bool
                    ) -> tuple[Security | None, str | None]:
    """The Security to connect to `address` with, and the warning to print (None: no
    warning), or a ValueError saying why the connection is refused and what to do."""
    scheme, location = parse_address(address)
    security = credentials.security()
    if scheme == "tls":
        if security is None or not (security.tls_client_cert and security.tls_client_key):
            raise ValueError(
                f"--scheduler: {address} is a TLS scheduler: give --tls-ca-file (the "
                f"cluster's CA), --tls-cert and --tls-key (a certificate it signed and its "
                f"key), or set them in dask's configuration (distributed.comm.tls.*)")
        return security, None
    if scheme != "tcp":
        raise ValueError(f"--scheduler: {address!r}: expected a tls:// or tcp:// address")
    if any(v is not None for v in (credentials.ca_file, credentials.cert, credentials.key)):
        raise ValueError(f"--scheduler: {address} is a plain tcp:// address but TLS files "
                         f"were given: use tls://{location}")
    host, _ = parse_host_port(location)
    if is_loopback(host):
        return None, None
    if not insecure:
        raise ValueError(
            f"--scheduler: {address} is plain TCP to another machine: anyone who can reach "
            f"that port can run code on every worker. Start the scheduler and workers with "
            f"TLS (docs/batch.md, 'A cluster over TLS') and connect to tls://{location} "
            f"with --tls-ca-file, --tls-cert and --tls-key; or, on a network where every "
            f"machine is trusted, pass --insecure")
    return None, INSECURE_WARNING.format(address=address)


def connect(address: str, credentials: ClusterCredentials, insecure: bool):
    """A distributed.Client to the scheduler at `address` (check_scheduler's rules;
    its warning printed to stderr)."""
    from distributed import Client

    security, warning = check_scheduler(address, credentials, insecure)
    if warning:
        print(warning, file=sys.stderr)
    try:
        return Client(address, timeout=CONNECT_TIMEOUT, security=security)
    except OSError as exc:
        raise ValueError(f"--scheduler: cannot reach {address} ({exc})") from None
