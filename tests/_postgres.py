"""A throwaway PostgreSQL cluster for the store tests: initdb in a temporary directory,
pg_ctl start on a free port with its unix socket in that directory, stopped after.

Without PostgreSQL's binaries (Debian's ``postgresql`` package) or psycopg the tests
that need it skip and say why; with ``MUSTPASS_REQUIRE`` naming ``postgresql`` (a comma
list) that skip is a failure.
"""

from __future__ import annotations

import glob
import os
import pwd
import shutil
import socket
import subprocess
import tempfile
from contextlib import contextmanager
from pathlib import Path
from typing import Iterator

import pytest

__all__ = ["postgres_cluster", "required"]


def required() -> bool:
    """``MUSTPASS_REQUIRE`` names postgresql: a missing cluster fails instead of skipping."""
    return "postgresql" in {w.strip().lower() for w in os.environ.get("MUSTPASS_REQUIRE", "").split(",")}


def _skip(reason: str) -> None:
    if required():
        pytest.fail(f"MUSTPASS_REQUIRE names postgresql, but {reason}")
    pytest.skip(reason)


def _bindir() -> Path | None:
    for d in sorted(glob.glob("/usr/lib/postgresql/*/bin"), reverse=True):
        if Path(d, "initdb").exists():
            return Path(d)
    found = shutil.which("initdb")
    return Path(found).parent if found else None


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


@contextmanager
def postgres_cluster() -> Iterator[str]:
    """Yields the URL of a fresh database (``postgresql://mustpass@/postgres?host=...``)."""
    try:
        import psycopg  # noqa: F401
    except ImportError:
        _skip("psycopg is not installed (pip install 'psycopg[binary]')")
    bindir = _bindir()
    if bindir is None:
        _skip("PostgreSQL's initdb is not installed (Debian: apt-get install postgresql)")
    user: list[str] = []
    if os.geteuid() == 0:  # initdb refuses root: run the cluster as an unprivileged user
        try:
            pwd.getpwnam("postgres")
        except KeyError:
            _skip("running as root and there is no 'postgres' user to run the cluster as")
        user = ["runuser", "-u", "postgres", "--"]
    tmp = Path(tempfile.mkdtemp(prefix="mustpass-pg-"))
    data, sock = tmp / "data", tmp / "sock"
    sock.mkdir()
    if user:
        shutil.chown(tmp, "postgres")
        shutil.chown(sock, "postgres")
        tmp.chmod(0o755)
    port = _free_port()
    started = False
    try:
        r = subprocess.run([*user, str(bindir / "initdb"), "-D", str(data), "-U", "mustpass", "-A", "trust",
                            "--no-sync", "-E", "UTF8"], capture_output=True, text=True, timeout=120)
        if r.returncode != 0:
            _skip(f"initdb failed: {(r.stderr or r.stdout).strip().splitlines()[-1:]}")
        opts = f"-p {port} -k {sock} -c listen_addresses='' -c fsync=on -c max_connections=200"
        r = subprocess.run([*user, str(bindir / "pg_ctl"), "-D", str(data), "-o", opts, "-w", "-t", "60",
                            "-l", str(tmp / "log"), "start"], capture_output=True, text=True, timeout=120)
        if r.returncode != 0:
            _skip(f"pg_ctl start failed: {(r.stderr or r.stdout).strip().splitlines()[-1:]}")
        started = True
        yield f"postgresql://mustpass@/postgres?host={sock}&port={port}"
    finally:
        if started:
            subprocess.run([*user, str(bindir / "pg_ctl"), "-D", str(data), "-m", "immediate", "-w", "stop"],
                           capture_output=True, timeout=120)
        shutil.rmtree(tmp, ignore_errors=True)
