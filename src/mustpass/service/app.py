"""The HTTP JSON service: FastAPI app factory :func:`create_app`.

Endpoints (JSON; OpenAPI docs at ``/docs``, the operator's console at ``/``):

====================================  ===================================================
``GET /graphs``                       the loaded graphs: name, size, directedness
``GET /graphs/{name}``                nodes (with coordinates, or a layout) and edges
``POST /solve``                       one instance -> the ``mustpass solve --json`` object
``POST /missions``                    a mission (one :class:`~mustpass.Planner`) and its plan
``GET /missions``                     every stored mission: state, version, graph
``GET /missions/{id}``                its state, plan and replans
``POST /missions/{id}/events``        block, unblock, set_weight, advance, add / remove a
                                      waypoint -> the mission with its new plan
``GET /missions/{id}/events``         its events, with their times and plans
``DELETE /missions/{id}``             forget it and its history
``GET /health``                       ``{"status": "ok"}`` when the store answers (no token)
====================================  ===================================================

Graphs are loaded when the app is made; clients name one only by the name it was
loaded under, never by a file path. Solves run in a bounded pool of worker threads,
off the event loop: the solvers release the GIL in their native code (the DP,
HiGHS, CP-SAT, scipy's Dijkstra) or return to Python every few milliseconds (the
branch and bound), so a long solve slows other requests but never stalls them.
Missions and their events are committed to a store (:mod:`mustpass.service.store`)
before they are acknowledged; ``Idempotency-Key`` makes a retried request return its
first answer (:mod:`mustpass.service.book`). Every error is a JSON object
``{"error": CODE, "detail": MESSAGE}`` with a 4xx status.
"""

from __future__ import annotations

import asyncio
import functools
import hmac
import json
import time
from concurrent.futures import ThreadPoolExecutor
from contextlib import asynccontextmanager
from dataclasses import dataclass
from importlib import resources
from typing import Annotated, Any, Callable, Hashable, Literal, Union

import networkx as nx
import numpy as np
import orjson
from fastapi import Depends, FastAPI, Header, Request
from fastapi.exceptions import RequestValidationError
from fastapi.responses import FileResponse, JSONResponse, Response
from fastapi.security import HTTPAuthorizationCredentials, HTTPBearer
from fastapi.staticfiles import StaticFiles
from pydantic import BaseModel, ConfigDict, Field
from starlette.exceptions import HTTPException as StarletteHTTPException

import mustpass
from mustpass.errors import MustpassError, SolverError, UnknownNodeError, WeightError
from mustpass.graph import CompiledGraph, compile_graph, graph_hash
from mustpass.service.book import Book, Built
from mustpass.service.book import clean as _clean
from mustpass.service.errors import ServiceError
from mustpass.service.missions import Mission, UnknownEdgeError
from mustpass.service.store import GroupCommit, MemoryStore, Store, StoreError
from mustpass.solvers.registry import get_solver

__all__ = ["create_app", "Limits", "warm_up"]


@dataclass(frozen=True)
class Limits:
    """What one server accepts; beyond each, a 4xx JSON error.

    Attributes
    ----------
    max_body_bytes:
        Largest request body (413 beyond).
    max_mandatory:
        Most mandatory nodes (or waypoints) in one request or mission (422 beyond).
    max_time_limit:
        Largest ``time_limit`` in seconds (422 beyond); a request without one gets
        its solver's default (the paper solver's 3 s) or this.
    max_missions:
        Missions held in the store at once, expired ones not counted (429 beyond;
        idle ones expire after ``mission_ttl_s``).
    workers:
        Solver threads.
    max_pending:
        Solves running or queued at once (429 beyond).
    max_weight:
        Largest weight a ``set_weight`` event may set.
    mission_ttl_s:
        A mission untouched this long (wall-clock seconds, whichever process
        touched it) expires: out of the active set, its events refused (409), its
        history kept until ``DELETE``.
    """

    max_body_bytes: int = 1 << 20
    max_mandatory: int = 64
    max_time_limit: float = 30.0
    max_missions: int = 100
    workers: int = 2
    max_pending: int = 64
    max_weight: float = 1e12
    mission_ttl_s: float = 3600.0


# ---------------------------------------------------------------------------- schemas

IdempotencyKey = Annotated[str | None, Header(alias="Idempotency-Key", max_length=255,
                                             description="a retry with the same key returns the first answer and "
                                                         "applies nothing twice")]

NodeId = Annotated[Union[str, int], Field(description="a node id, as `mustpass solve` prints it")]


class _Body(BaseModel):
    model_config = ConfigDict(extra="forbid")


class SolveRequest(_Body):
    graph: str = Field(description="name of a loaded graph (GET /graphs)")
    start: NodeId
    end: NodeId | None = Field(None, description="default: the start (a closed walk)")
    mandatory: list[NodeId] = Field(default_factory=list, description="nodes to visit, any order")
    solver: str = Field("auto", description="a solver name (`mustpass solvers`) or auto")
    time_limit: float | None = Field(None, ge=0, allow_inf_nan=False,
                                     description="seconds for the whole solve (capped by the server)")
    time_windows: dict[str, tuple[float, float]] | None = Field(
        None, description="node -> [earliest, latest]: service starts in the window; a window on the end bounds "
                          "the arrival there (travel time is the weight)")
    service_time: dict[str, float] | None = Field(None, description="node -> time served before leaving (>= 0)")
    start_time: float = Field(0.0, ge=0, allow_inf_nan=False, description="departure time from the start")
    precedence: list[tuple[NodeId, NodeId]] | None = Field(
        None, description="[a, b] pairs: if b is served, a is served before b")
    optional: dict[str, float] | None = Field(None, description="node -> reward: waypoints the walk may serve")
    objective: Literal["cost", "arrival", "reward"] = Field(
        "cost", description="cost (plus the rewards left unserved), arrival (time at the end) or reward "
                            "(maximised within the budget)")
    budget: float | None = Field(None, ge=0, allow_inf_nan=False, description="the walk's cost may not exceed it")
    legs: Literal["shortest", "direct"] = Field(
        "shortest", description="shortest: legs are cheapest paths; direct: a leg is the single arc")
    open_end: bool = Field(False, description="the walk ends at its last served waypoint (end must be absent)")

    def mission(self, g: _Graph) -> dict[str, Any]:
        """The mission keywords of :func:`mustpass.solve`, node ids mapped (only those given)."""
        kw: dict[str, Any] = {}
        if self.time_windows:
            kw["time_windows"] = {g.node(v, "time_windows: node"): tuple(w) for v, w in self.time_windows.items()}
        if self.service_time:
            kw["service_time"] = {g.node(v, "service_time: node"): t for v, t in self.service_time.items()}
        if self.start_time:
            kw["start_time"] = self.start_time
        if self.precedence:
            kw["precedence"] = [(g.node(a, "precedence: node"), g.node(b, "precedence: node"))
                                for a, b in self.precedence]
        if self.optional:
            kw["optional"] = {g.node(v, "optional: node"): r for v, r in self.optional.items()}
        if self.objective != "cost":
            kw["objective"] = self.objective
        if self.budget is not None:
            kw["budget"] = self.budget
        if self.legs != "shortest":
            kw["legs"] = self.legs
        return kw

    def end_node(self, g: _Graph) -> Hashable | None:
        """The end node id (``None`` for an open end)."""
        if self.open_end:
            if self.end is not None:
                raise ServiceError(422, "invalid_request", "open_end takes no end node")
            return None
        return g.node(self.end if self.end is not None else self.start, "end node")


class MissionRequest(SolveRequest):
    blocked: list[tuple[NodeId, NodeId]] = Field(default_factory=list, description="edges blocked from the start")


class _EventBody(_Body):
    if_version: int | None = Field(None, ge=0, description="apply only if the mission is at this version "
                                   "(409 when another event came first)")


class EdgeEvent(_EventBody):
    type: Literal["block", "unblock"]
    u: NodeId
    v: NodeId


class WeightEvent(_EventBody):
    type: Literal["set_weight"]
    u: NodeId
    v: NodeId
    weight: float = Field(ge=0, allow_inf_nan=False)


class AdvanceEvent(_EventBody):
    type: Literal["advance"]
    at: int | None = Field(None, ge=0, description="the vehicle is at plan.path[at]")
    node: NodeId | None = Field(None, description="or: at the first visit of this node after the start")
    time: float | None = Field(None, ge=0, allow_inf_nan=False,
                               description="the vehicle's clock there (default: the plan's schedule)")


class WaypointEvent(_EventBody):
    type: Literal["add_waypoint", "remove_waypoint"]
    node: NodeId


Event = Annotated[Union[EdgeEvent, WeightEvent, AdvanceEvent, WaypointEvent], Field(discriminator="type")]


class StatsOut(BaseModel):
    nodes: int
    backtracks: int
    time_s: float
    extra: dict[str, Any]


class ScheduleOut(BaseModel):
    node: str
    index: int = Field(description="its position in path")
    arrival: float | None
    start: float | None
    departure: float | None


class SolutionOut(BaseModel):
    """The object ``mustpass solve --json`` prints."""

    status: Literal["optimal", "feasible", "infeasible", "unknown"]
    cost: float | None
    path: list[str]
    mandatory_order: list[str]
    lower_bound: float | None
    gap: float | None
    solver: str
    solver_reason: str
    message: str
    stats: StatsOut
    incumbents: list[list[float | None]]
    objective: float | None
    objective_bound: float | None
    objective_kind: Literal["cost", "arrival", "reward"]
    served: list[str]
    schedule: list[ScheduleOut]


class ReplanOut(BaseModel):
    event: dict[str, Any]
    start: str = Field(alias="from")
    status: str
    cost: float | None
    solver: str
    time_s: float


class MissionOut(BaseModel):
    id: str
    version: int = Field(description="events applied since the start (0: just created)")
    state: Literal["active", "finished", "expired"]
    graph: str
    position: str
    end: str | None
    clock: float = Field(description="the mission's time at the vehicle's position")
    constraints: dict[str, Any] = Field(description="the mission keywords in force (node ids as text)")
    waypoints: list[str]
    driven: list[str]
    blocked: list[list[str]]
    solver: str
    time_limit: float | None
    plan: SolutionOut | None
    replans: list[ReplanOut]


class MissionSummary(BaseModel):
    id: str
    graph: str
    state: Literal["active", "finished", "expired"]
    version: int
    created: str = Field(description="ISO 8601, UTC")
    touched: str = Field(description="when its last event was applied (ISO 8601, UTC)")
    problem: Literal["graph_not_loaded", "graph_changed"] | None = Field(
        description="why its events are refused here (409), if they are")


class EventOut(BaseModel):
    version: int = Field(description="the mission's version after it (0: the creation)")
    time: str = Field(description="when it was applied (ISO 8601, UTC)")
    event: dict[str, Any]
    idempotency_key: str | None = Field(description="the request's Idempotency-Key, if it had one")
    request: dict[str, Any] | None = Field(None, description="version 0: the creation request")
    status: str
    cost: float | None
    solver: str
    time_s: float
    plan: SolutionOut | None


class GraphSummary(BaseModel):
    name: str
    nodes: int
    edges: int
    directed: bool


class NodeOut(BaseModel):
    id: str
    x: float
    y: float
    label: str | None = None


class GraphOut(GraphSummary):
    weight: str | None
    coordinates: Literal["file", "layout"]
    aspect: float = Field(description="y unit / x unit for drawing (1 / cos(latitude) for longitude, latitude)")
    node_list: list[NodeOut]
    edge_list: list[tuple[str, str, float]]


class ErrorOut(BaseModel):
    error: str
    detail: str


_ERRORS = {code: {"model": ErrorOut} for code in (400, 401, 404, 409, 413, 422, 429)}


# ---------------------------------------------------------------------------- state


@dataclass(eq=False)
class _Graph:
    name: str
    G: nx.Graph
    cg: CompiledGraph
    ids: dict[str, Hashable]
    json: bytes | None = None

    def node(self, text: Any, role: str) -> Hashable:
        try:
            return self.ids[str(text)]
        except KeyError:
            raise UnknownNodeError(f"{role} {str(text)!r} is not in graph {self.name!r}") from None


def _graph_json(g: _Graph) -> bytes:
    """``GET /graphs/{name}``, rendered once."""
    from mustpass.plot import map_aspect, node_positions

    G, cg = g.G, g.cg
    try:
        pos = node_positions(G)
        file_coords = all(("x" in d and "y" in d) or "pos" in d for _, d in G.nodes(data=True))
    except (TypeError, ValueError, IndexError):  # coordinates that are not numbers: draw a layout
        pos, file_coords = nx.random_layout(G, seed=0), False
    xy = np.array([pos[v] for v in cg.nodes], dtype=float).reshape(-1, 2)
    nodes = []
    for v, (x, y) in zip(cg.nodes, xy.tolist()):
        label = G.nodes[v].get("label")
        nodes.append({"id": str(v), "x": x, "y": y, "label": None if label is None else str(label)})
    coo = cg.csr.tocoo()
    edges = [[str(cg.nodes[a]), str(cg.nodes[b]), w] for a, b, w in zip(coo.row.tolist(), coo.col.tolist(),
                                                                         coo.data.tolist())
             if cg.directed or a < b]
    body = {"name": g.name, "nodes": cg.n, "edges": len(edges), "directed": cg.directed, "weight": cg.weight,
            "coordinates": "file" if file_coords else "layout", "aspect": map_aspect(G, xy),
            "node_list": nodes, "edge_list": edges}
    return json.dumps(body).encode()


def _json(body: Any, status: int = 200) -> Response:
    """``body`` as a JSON response, non-finite floats as ``null``. orjson encodes it
    (several times faster than :mod:`json` on a mission's answer, and it writes
    non-finite floats as ``null`` itself); what it cannot take (an integer beyond 64
    bits) goes through :func:`_clean` and :mod:`json`."""
    try:
        content = orjson.dumps(body, option=orjson.OPT_NON_STR_KEYS | orjson.OPT_SERIALIZE_NUMPY)
    except TypeError:
        content = json.dumps(_clean(body), ensure_ascii=False, allow_nan=False, separators=(",", ":")).encode()
    return Response(content, status_code=status, media_type="application/json")


def _tiny_graph() -> nx.Graph:
    G = nx.cycle_graph(6)
    nx.set_edge_attributes(G, 1, "weight")
    G.add_edge(0, 3, weight=2)
    return G


def warm_up(graphs: dict[str, nx.Graph] | None = None) -> float:
    """Pay the one-off start-up costs (imports, numba's cached kernels, OR-Tools, HiGHS)
    before the first request; returns the seconds it took.

    Every solver ``auto`` can choose and the paper solver run once through
    :func:`mustpass.warmup.warm_up` (seven mandatory nodes: past dp's enumeration of
    small ``k``, so its numba sweep is loaded too), then a planner's repair kernels
    and one solve per loaded graph.
    """
    from mustpass.warmup import warm_up as warm_solvers

    t0 = time.perf_counter()
    G = _tiny_graph()
    warm_solvers("dp", "bnb", "ilp", "cpsat", "paper")
    p = mustpass.Planner(G)
    p.solve(0, 5, [2, 4])
    p.block(0, 1)
    p.unblock(0, 1)
    p.solve(0, 5, [2, 4])
    for H in (graphs or {}).values():
        nodes = list(H.nodes)
        mustpass.solve(H, nodes[0], nodes[-1], nodes[1 : min(4, len(nodes) - 1)])
    return time.perf_counter() - t0


def _compile_planner() -> None:
    """One block and unblock on a 6-node planner: its repair kernels are compiled (or
    loaded from numba's cache) here, not by two solver threads at once."""
    p = mustpass.Planner(_tiny_graph())
    p.solve(0, 5, [2, 4])
    p.block(0, 1)
    p.unblock(0, 1)


class _State:
    def __init__(self, graphs: dict[str, nx.Graph], token: str | None, limits: Limits, store: Store) -> None:
        self.limits = limits
        self.token = token
        self.graphs: dict[str, _Graph] = {}
        for name, G in graphs.items():
            cg = compile_graph(G)
            self.graphs[name] = _Graph(name, G, cg, {str(v): v for v in cg.nodes})
        self.store = store
        hashes = {name: graph_hash(g.G, g.cg.weight or "weight") for name, g in self.graphs.items()}
        self.book = Book(store, hashes, self.build, limits.mission_ttl_s, limits.max_missions, self.check_event)
        self.commit = GroupCommit(store)
        self.locks: dict[str, asyncio.Lock] = {}
        self.pool = ThreadPoolExecutor(max_workers=limits.workers, thread_name_prefix="mustpass-solve")
        self.pending = 0
        self.warm_s: float | None = None

    def build(self, body: dict[str, Any]) -> Built:
        """The mission of a stored creation body (``request``, the resolved ``time_limit``)."""
        req = MissionRequest.model_validate(body["request"])
        g = self.graph(req.graph)
        s = g.node(req.start, "start node")
        d = req.end_node(g)
        M = list(dict.fromkeys(g.node(m, "mandatory node") for m in req.mandatory))
        mission = Mission(g.name, g.cg, g.ids, s, d, M, req.solver, body["time_limit"], constraints=req.mission(g))
        return Built(mission, [(str(u), str(v)) for u, v in req.blocked])

    def check_event(self, mission: Mission, event: dict[str, Any]) -> None:
        """Refuse an event the limits forbid (once the mission is known to exist)."""
        if event["type"] == "set_weight" and event["weight"] > self.limits.max_weight:
            raise ServiceError(422, "invalid_weight", f"weight {event['weight']:g}: this server allows at most "
                               f"{self.limits.max_weight:g}")
        if event["type"] == "add_waypoint" and len(mission.waypoints) >= self.limits.max_mandatory:
            raise ServiceError(422, "too_many_mandatory", f"the mission has {len(mission.waypoints)} waypoints: "
                               f"this server takes at most {self.limits.max_mandatory}")

    def graph(self, name: str) -> _Graph:
        try:
            return self.graphs[name]
        except KeyError:
            raise ServiceError(404, "unknown_graph", f"graph {name!r} is not loaded; loaded: "
                               f"{', '.join(self.graphs) or 'none'}") from None

    def lock(self, mid: str) -> asyncio.Lock:
        """The lock that keeps a mission's events in order in this process (the store's
        version check orders them across processes)."""
        return self.locks.setdefault(mid, asyncio.Lock())

    def check(self, req: SolveRequest) -> float | None:
        """Refuse what the limits forbid; the time limit to solve with."""
        lim = self.limits
        if len(req.mandatory) > lim.max_mandatory:
            raise ServiceError(422, "too_many_mandatory", f"{len(req.mandatory)} mandatory nodes: this server "
                               f"takes at most {lim.max_mandatory}")
        if req.time_limit is not None and req.time_limit > lim.max_time_limit:
            raise ServiceError(422, "time_limit_too_long", f"time_limit {req.time_limit:g} s: this server "
                               f"allows at most {lim.max_time_limit:g} s")
        if req.solver != "auto":
            get_solver(req.solver)  # SolverError (400) naming the solvers
        if req.time_limit is not None:
            return req.time_limit
        default = None if req.solver == "auto" else get_solver(req.solver).default_time_limit
        return min(default, lim.max_time_limit) if default is not None else lim.max_time_limit

    async def run(self, fn: Callable[..., Any], *args: Any, **kwargs: Any) -> Any:
        """``fn(*args, **kwargs)`` in the worker pool; 429 when too many are pending."""
        if self.pending >= self.limits.max_pending:
            raise ServiceError(429, "busy", f"{self.pending} solves are pending (at most "
                               f"{self.limits.max_pending}); retry later")
        self.pending += 1
        try:
            return await asyncio.get_running_loop().run_in_executor(self.pool, functools.partial(fn, *args, **kwargs))
        finally:
            self.pending -= 1


# ---------------------------------------------------------------------------- the app


class _BodyLimit:
    """ASGI middleware: 413 for a body over ``max_bytes``, declared or streamed.

    A body without a declared length is read here first (at most ``max_bytes``) and
    handed on whole, so the limit holds before any handler parses it.
    """

    def __init__(self, app: Any, max_bytes: int) -> None:
        self.app, self.max_bytes = app, max_bytes

    async def _refuse(self, send: Any, status: int, code: str, detail: str) -> None:
        body = json.dumps({"error": code, "detail": detail}).encode()
        await send({"type": "http.response.start", "status": status,
                    "headers": [(b"content-type", b"application/json"), (b"content-length", str(len(body)).encode())]})
        await send({"type": "http.response.body", "body": body})

    async def __call__(self, scope: Any, receive: Any, send: Any) -> None:
        if scope["type"] != "http":
            return await self.app(scope, receive, send)
        too_big = f"the request body exceeds {self.max_bytes} bytes"
        declared = dict(scope.get("headers") or []).get(b"content-length")
        if declared is not None:
            try:
                size = int(declared)
            except ValueError:
                return await self._refuse(send, 400, "bad_request", "invalid Content-Length header")
            if size > self.max_bytes:
                return await self._refuse(send, 413, "body_too_large", too_big)
            return await self.app(scope, receive, send)
        chunks, seen = [], 0
        while True:
            message = await receive()
            if message["type"] != "http.request":
                return  # the client went away
            chunks.append(message.get("body", b""))
            seen += len(chunks[-1])
            if seen > self.max_bytes:
                return await self._refuse(send, 413, "body_too_large", too_big)
            if not message.get("more_body", False):
                break
        replayed = False

        async def replay() -> Any:
            nonlocal replayed
            if not replayed:
                replayed = True
                return {"type": "http.request", "body": b"".join(chunks), "more_body": False}
            return await receive()

        await self.app(scope, replay, send)


def create_app(
    graphs: dict[str, nx.Graph],
    token: str | None = None,
    limits: Limits = Limits(),
    *,
    warm: bool = True,
    store: Store | str | None = None,
) -> FastAPI:
    """The service over ``graphs`` (name -> networkx graph), compiled here.

    Parameters
    ----------
    graphs:
        The graphs clients may use, by the name they are served under.
    token:
        When set, every API request must carry ``Authorization: Bearer TOKEN``
        (the console page, its files, ``/docs`` and ``/health`` hold no data and
        need none).
    limits:
        See :class:`Limits`.
    warm:
        Run :func:`warm_up` at start-up, before the first request is served.
    store:
        Where missions and their events are committed before they are acknowledged
        (:func:`mustpass.service.store.open_store`: ``"memory"``, an SQLite file, a
        ``postgresql://`` URL, or a :class:`~mustpass.service.store.Store`); default:
        memory, nothing kept after the process.

    Examples
    --------
    >>> import mustpass
    >>> from fastapi.testclient import TestClient
    >>> app = create_app({"maneuver": mustpass.scenario("maneuver")}, warm=False)
    >>> with TestClient(app) as client:
    ...     client.post("/solve", json={"graph": "maneuver", "start": "0", "end": "14",
    ...                                 "mandatory": ["3", "7"]}).json()["status"]
    'optimal'
    """
    owned = not isinstance(store, Store)  # opened here: closed when the app stops
    if store is None:
        store = MemoryStore()
    elif not isinstance(store, Store):
        from mustpass.service.store import open_store

        store = open_store(store)
    state = _State(graphs, token, limits, store)

    @asynccontextmanager
    async def lifespan(app: FastAPI):  # noqa: ANN202
        if warm:
            state.warm_s = await asyncio.get_running_loop().run_in_executor(
                state.pool, warm_up, {n: g.G for n, g in state.graphs.items()})
        else:  # the planner compiles its repair kernels on first use: once, before two threads race to
            await asyncio.get_running_loop().run_in_executor(state.pool, _compile_planner)
        yield
        state.pool.shutdown(wait=False, cancel_futures=True)
        state.commit.close()
        if owned:
            state.store.close()

    bearer = HTTPBearer(auto_error=False, description="the server's --token, when it was started with one")

    async def authorized(cred: HTTPAuthorizationCredentials | None = Depends(bearer)) -> None:
        if state.token is None:
            return
        if cred is None or not hmac.compare_digest(cred.credentials.encode(), state.token.encode()):
            raise ServiceError(401, "unauthorized", "this server needs 'Authorization: Bearer <token>'")

    app = FastAPI(title="mustpass", version=mustpass.__version__, lifespan=lifespan, responses=_ERRORS,
                  description="Shortest walks through mandatory nodes, replanned just in time.")
    app.state.mustpass = state
    app.add_middleware(_BodyLimit, max_bytes=limits.max_body_bytes)
    api = [Depends(authorized)]

    @app.exception_handler(ServiceError)
    async def _service_error(request: Request, e: ServiceError) -> JSONResponse:
        headers = {"WWW-Authenticate": "Bearer"} if e.status == 401 else None
        return JSONResponse({"error": e.code, "detail": e.detail}, status_code=e.status, headers=headers)

    @app.exception_handler(MustpassError)
    async def _mustpass_error(request: Request, e: MustpassError) -> JSONResponse:
        if isinstance(e, StoreError):
            status, code = 503, "store_unavailable"
        elif isinstance(e, (UnknownNodeError, UnknownEdgeError)):
            status, code = 404, "unknown_node" if isinstance(e, UnknownNodeError) else "unknown_edge"
        elif isinstance(e, WeightError):
            status, code = 422, "invalid_weight"
        elif isinstance(e, SolverError):
            status, code = 400, "solver_error"
        else:
            status, code = 400, "bad_request"
        return JSONResponse({"error": code, "detail": str(e)}, status_code=status)

    @app.exception_handler(RequestValidationError)
    async def _invalid(request: Request, e: RequestValidationError) -> JSONResponse:
        parts = [f"{'.'.join(str(p) for p in err.get('loc', ()))}: {err.get('msg', 'invalid')}" for err in e.errors()]
        return JSONResponse({"error": "invalid_request", "detail": "; ".join(parts) or "invalid request"},
                            status_code=422)

    @app.exception_handler(StarletteHTTPException)
    async def _http(request: Request, e: StarletteHTTPException) -> JSONResponse:
        code = {404: "not_found", 405: "method_not_allowed"}.get(e.status_code, "http_error")
        return JSONResponse({"error": code, "detail": str(e.detail)}, status_code=e.status_code,
                            headers=getattr(e, "headers", None))

    static = resources.files("mustpass.service") / "static"
    app.mount("/static", StaticFiles(directory=str(static)), name="static")

    @app.get("/", include_in_schema=False)
    async def console() -> FileResponse:
        return FileResponse(str(static / "index.html"), media_type="text/html")

    @app.get("/favicon.ico", include_in_schema=False)
    async def favicon() -> Response:
        return Response(status_code=204)

    @app.get("/health", summary="Liveness: the process answers and its store does", response_model=dict[str, Any])
    async def health() -> JSONResponse:
        try:
            held = await asyncio.wait_for(asyncio.to_thread(state.store.held), timeout=5.0)
        except Exception as e:  # noqa: BLE001 - any failure of the store is what this reports
            return JSONResponse({"status": "unavailable", "store": state.store.kind,
                                 "detail": f"the store does not answer: {e or type(e).__name__}"}, status_code=503)
        return JSONResponse({"status": "ok", "warm_s": state.warm_s, "store": state.store.kind, "missions": held})

    @app.get("/graphs", dependencies=api, response_model=list[GraphSummary], summary="The loaded graphs")
    async def list_graphs() -> list[dict[str, Any]]:
        return [{"name": g.name, "nodes": g.cg.n, "directed": g.cg.directed,
                 "edges": g.cg.num_arcs if g.cg.directed else g.cg.num_arcs // 2} for g in state.graphs.values()]

    @app.get("/graphs/{name}", dependencies=api, response_model=GraphOut, summary="Nodes and edges of a graph",
             response_class=Response)
    async def get_graph(name: str) -> Response:
        g = state.graph(name)
        if g.json is None:
            g.json = await state.run(_graph_json, g)
        return Response(g.json, media_type="application/json")

    @app.post("/solve", dependencies=api, response_model=SolutionOut, response_class=JSONResponse,
              summary="Solve one instance (the `mustpass solve --json` object)")
    async def solve(req: SolveRequest) -> JSONResponse:
        g = state.graph(req.graph)
        time_limit = state.check(req)
        s = g.node(req.start, "start node")
        d = req.end_node(g)
        M = [g.node(m, "mandatory node") for m in req.mandatory]
        sol = await state.run(mustpass.solve, g.cg, s, d, M, solver=req.solver, time_limit=time_limit,
                              **req.mission(g))
        return _json(sol.to_dict())

    @app.post("/missions", dependencies=api, response_model=MissionOut, status_code=201, response_class=JSONResponse,
              summary="Start a mission: a planner of its own and its first plan, committed to the store")
    async def create_mission(req: MissionRequest, idempotency_key: IdempotencyKey = None) -> JSONResponse:
        g = state.graph(req.graph)
        time_limit = state.check(req)
        body = {"request": req.model_dump(mode="json"), "time_limit": time_limit}
        answer, _ = await state.run(state.book.create, body, g.name, idempotency_key)
        return _json(answer, 201)

    @app.get("/missions", dependencies=api, response_model=list[MissionSummary], response_class=JSONResponse,
             summary="Every stored mission with its state (active, finished, expired)")
    async def list_missions() -> JSONResponse:
        return _json(await state.run(state.book.list))

    @app.get("/missions/{mission_id}", dependencies=api, response_model=MissionOut, response_class=JSONResponse,
             summary="A mission's state, plan and replans")
    async def get_mission(mission_id: str) -> JSONResponse:
        return _json(await state.run(state.book.get, mission_id))

    @app.get("/missions/{mission_id}/events", dependencies=api, response_model=list[EventOut],
             response_class=JSONResponse, summary="A mission's events, oldest first, with the plan each produced")
    async def mission_events(mission_id: str) -> JSONResponse:
        return _json(await state.run(state.book.history, mission_id))

    @app.post("/missions/{mission_id}/events", dependencies=api, response_model=MissionOut,
              response_class=JSONResponse, summary="Apply an event and replan from where the vehicle is")
    async def mission_event(mission_id: str, event: Event, idempotency_key: IdempotencyKey = None) -> JSONResponse:
        body = event.model_dump(exclude={"if_version"})
        book = state.book
        async with state.lock(mission_id):
            for _ in range(20):
                answer, pending = await state.run(book.prepare, mission_id, body, idempotency_key, event.if_version)
                if pending is None:
                    break
                try:
                    ok = await asyncio.wrap_future(state.commit.submit(pending.item))
                except BaseException:
                    book.evict(mission_id)
                    raise
                if ok:
                    answer = book.settle(pending)
                    break
                book.evict(mission_id)  # another process came first: catch up and try again
            else:
                raise ServiceError(409, "version_conflict", f"mission {mission_id!r} changed under every try; retry")
        return _json(answer)

    @app.delete("/missions/{mission_id}", dependencies=api, status_code=204, response_class=Response,
                summary="Forget a mission and its history")
    async def delete_mission(mission_id: str) -> Response:
        async with state.lock(mission_id):
            await state.run(state.book.delete, mission_id)
        state.locks.pop(mission_id, None)
        return Response(status_code=204)

    return app
