"""``mustpass serve``: an HTTP JSON service and an operator's console over loaded graphs.

Needs FastAPI and uvicorn (dependencies of the package). See :mod:`mustpass.service.app`
for the endpoints, :mod:`mustpass.service.store` for where missions are kept (SQLite,
PostgreSQL, memory), :mod:`mustpass.service.book` for how they are rebuilt and kept
exactly once, and :func:`serve` for running it.

>>> import mustpass
>>> from mustpass.service import create_app
>>> app = create_app({"exploration": mustpass.scenario("exploration")}, warm=False)
"""

from __future__ import annotations

import os
import pickle
import socket
import tempfile
import threading
import time
from contextlib import contextmanager
from pathlib import Path
from typing import Any, Iterator

import networkx as nx

from mustpass.service.app import Limits, create_app, warm_up

__all__ = ["create_app", "Limits", "serve", "serve_in_thread", "warm_up", "app_from_env", "SERVE_STATE_ENV"]

#: The environment variable that hands each worker process of ``serve(processes=N)``
#: the file its app is made from.
SERVE_STATE_ENV = "MUSTPASS_SERVE_STATE"


def serve(
    graphs: dict[str, nx.Graph],
    host: str = "127.0.0.1",
    port: int = 8000,
    token: str | None = None,
    limits: Limits = Limits(),
    *,
    warm: bool = True,
    log_level: str = "info",
    store: str = "memory",
    processes: int = 1,
    **uvicorn_options: Any,
) -> None:
    """Serve :func:`create_app` with uvicorn until interrupted. Binds to ``127.0.0.1``
    unless told otherwise.

    ``store`` is where missions are kept (:func:`mustpass.service.store.open_store`).
    With ``processes=1`` one process serves (solves in its thread pool); with more,
    uvicorn's supervisor runs that many worker processes on one socket, each with the
    graphs and a connection to the same store (a file or PostgreSQL: ``memory`` is
    refused), and restarts a worker that dies.
    """
    import uvicorn

    if processes <= 1:
        app = create_app(graphs, token=token, limits=limits, warm=warm, store=store)
        uvicorn.run(app, host=host, port=port, log_level=log_level, **uvicorn_options)
        return
    if store == "memory":
        from mustpass.service.store import StoreError

        raise StoreError("--processes above 1 needs a shared store (an SQLite file or postgresql://...), "
                         "not memory")
    fd, name = tempfile.mkstemp(prefix="mustpass-serve-", suffix=".pickle")
    try:
        with os.fdopen(fd, "wb") as f:  # mkstemp: readable by this user only (it may hold the token)
            pickle.dump({"graphs": graphs, "token": token, "limits": limits, "warm": warm, "store": store}, f)
        os.environ[SERVE_STATE_ENV] = name
        uvicorn.run("mustpass.service:app_from_env", factory=True, host=host, port=port, log_level=log_level,
                    workers=processes, **uvicorn_options)
    finally:
        os.environ.pop(SERVE_STATE_ENV, None)
        Path(name).unlink(missing_ok=True)


def app_from_env() -> Any:
    """The app of one worker process of ``serve(processes=N)``: :func:`create_app` over
    what the file named by ``$MUSTPASS_SERVE_STATE`` holds."""
    with open(os.environ[SERVE_STATE_ENV], "rb") as f:
        kw = pickle.load(f)
    return create_app(kw.pop("graphs"), **kw)


@contextmanager
def serve_in_thread(app: Any, host: str = "127.0.0.1", *, timeout_s: float = 60.0) -> Iterator[str]:
    """Run ``app`` with uvicorn in a background thread on a free port of ``host``;
    yields its base URL (``http://127.0.0.1:PORT``) once it accepts requests, and
    stops it on exit. For tests, benchmarks and embedding.
    """
    import uvicorn

    sock = socket.socket(socket.AF_INET, socket.SOCK_STREAM)
    sock.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)
    sock.bind((host, 0))
    port = sock.getsockname()[1]
    server = uvicorn.Server(uvicorn.Config(app, log_level="warning", access_log=False))
    thread = threading.Thread(target=server.run, kwargs={"sockets": [sock]}, daemon=True, name="mustpass-serve")
    thread.start()
    deadline = time.monotonic() + timeout_s
    while not server.started:
        if not thread.is_alive() or time.monotonic() > deadline:
            raise RuntimeError("the server did not start")
        time.sleep(0.01)
    try:
        yield f"http://{host}:{port}"
    finally:
        server.should_exit = True
        thread.join(timeout=10)
        sock.close()
