"""``mustpass serve``: an HTTP JSON service and an operator's console over loaded graphs.

Needs FastAPI and uvicorn (dependencies of the package). See :mod:`mustpass.service.app`
for the endpoints and :func:`serve` for running it.

>>> import mustpass
>>> from mustpass.service import create_app
>>> app = create_app({"exploration": mustpass.scenario("exploration")}, warm=False)
"""

from __future__ import annotations

import socket
import threading
import time
from contextlib import contextmanager
from typing import Any, Iterator

import networkx as nx

from mustpass.service.app import Limits, create_app, warm_up

__all__ = ["create_app", "Limits", "serve", "serve_in_thread", "warm_up"]


def serve(
    graphs: dict[str, nx.Graph],
    host: str = "127.0.0.1",
    port: int = 8000,
    token: str | None = None,
    limits: Limits = Limits(),
    *,
    warm: bool = True,
    log_level: str = "info",
    **uvicorn_options: Any,
) -> None:
    """Serve :func:`create_app` with uvicorn (one process; solves in its thread pool)
    until interrupted. Binds to ``127.0.0.1`` unless told otherwise."""
    import uvicorn

    app = create_app(graphs, token=token, limits=limits, warm=warm)
    uvicorn.run(app, host=host, port=port, log_level=log_level, **uvicorn_options)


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
