"""Builders of the two bundled scenario graphs, ``maneuver`` and ``exploration``.

The paper's graphs (Osanlou et al., §2 and §5.2) were never published, so these are
**synthetic** stand-ins built from an explicit, documented terrain model:

1. A table of named waypoints (hand-placed nominal coordinates) is jittered by a
   small seeded random offset, which keeps Delaunay free of co-circular ties, and
   rounded to the precision stored in the data file.
2. Candidate edges are the edges of the Delaunay triangulation of the waypoints
   (``scipy.spatial.Delaunay``), so every subset of them is planar.
3. Each candidate is classified by the terrain model: it is *blocked* when it is
   longer than the model's ``max_length``, crosses a barrier (river, drainage ditch)
   away from a crossing point (bridge, culvert), or touches an impassable area
   (gravel-pit pond, deep mud hole); otherwise it gets one terrain class: the
   crossing class when it crosses a barrier at a crossing point, else the class of a
   declared route (road, farm track, levee) when its two waypoints are consecutive
   on that route, else the slowest area class covering at least a third of its
   length, else the model's default class.
4. Degrees are repaired: while a waypoint has more than 5 edges its slowest edge
   whose removal keeps the graph connected and leaves the other end at least 2
   edges is removed; a waypoint with fewer than 2 edges gets back its fastest
   unblocked candidate.
5. Weights are traverse durations in seconds: ``round(length_m / base_speed *
   factor[terrain])``, at least 1.

Run ``python -m mustpass.scenarios.build`` to regenerate the data files
(``--check`` compares instead of writing); the output is byte for byte the shipped
files.
"""

from __future__ import annotations

import argparse
import json
import math
import sys
from dataclasses import dataclass, field
from pathlib import Path
from typing import Callable, Sequence

import networkx as nx
import numpy as np
from scipy.spatial import Delaunay

__all__ = [
    "DATA_DIR",
    "MODELS",
    "TerrainModel",
    "build",
    "build_maneuver",
    "build_exploration",
    "make_card",
    "render",
    "write_all",
    "main",
]

DATA_DIR = Path(__file__).resolve().with_name("data")

Point = tuple[float, float]

# --------------------------------------------------------------------------------------
# The terrain model
# --------------------------------------------------------------------------------------


@dataclass(frozen=True)
class Site:
    """A waypoint: key (used by routes), label, kind, nominal local coordinates (m)."""

    key: str
    label: str
    kind: str
    x: float
    y: float


@dataclass(frozen=True)
class Barrier:
    """A line that blocks movement (river, ditch) except near its crossing points."""

    name: str
    line: tuple[Point, ...]
    crossings: tuple[Point, ...]
    crossing_terrain: str
    tolerance: float  # metres between an edge's crossing and a crossing point


@dataclass(frozen=True)
class Area:
    """A polygon of one terrain class (or impassable, for obstacles)."""

    name: str
    terrain: str
    polygon: tuple[Point, ...]


@dataclass(frozen=True)
class Route:
    """A declared road / track / levee through consecutive waypoints (by key)."""

    name: str
    terrain: str
    keys: tuple[str, ...]


@dataclass(frozen=True)
class TerrainModel:
    name: str
    title: str
    description: str
    sites: tuple[Site, ...]
    factors: dict[str, float]  # terrain class -> duration factor (1 = base speed)
    terrain_notes: dict[str, str]
    default_terrain: str
    base_speed: float  # m/s on factor-1 terrain
    max_length: float  # m; longer candidate edges are blocked
    seed: int
    jitter: float  # m, half-width of the uniform jitter
    barriers: tuple[Barrier, ...] = ()
    obstacles: tuple[Area, ...] = ()
    areas: tuple[Area, ...] = ()
    routes: tuple[Route, ...] = ()
    coordinate_system: str = ""
    units: dict[str, str] = field(default_factory=dict)
    # local metres -> stored (x, y) and back; identity for maneuver, lon/lat for exploration
    to_stored: Callable[[float, float], Point] | None = None
    to_local: Callable[[float, float], Point] | None = None


def _circle(cx: float, cy: float, r: float, n: int = 24, ry: float | None = None) -> tuple[Point, ...]:
    ry = r if ry is None else ry
    return tuple(
        (round(cx + r * math.cos(2 * math.pi * k / n), 3), round(cy + ry * math.sin(2 * math.pi * k / n), 3))
        for k in range(n)
    )


# --------------------------------------------------------------------------------------
# Scenario 1: maneuver — a 300 m x 300 m muddy field, local metres
# --------------------------------------------------------------------------------------

_DITCH = ((150.0, 0.0), (142.0, 80.0), (158.0, 160.0), (152.0, 240.0), (165.0, 300.0))


def _maneuver_model() -> TerrainModel:
    sites = (
        Site("gate_sw", "SW field gate", "gate", 12, 20),
        Site("track_w", "west track, middle", "track", 12, 150),
        Site("track_nw", "NW track corner", "track", 18, 284),
        Site("track_n_w", "north track, west of culvert", "track", 110, 289),
        Site("track_n_e", "north track, east of culvert", "track", 214, 291),
        Site("corner_ne", "NE corner, hedge gap", "gap", 288, 282),
        Site("culv_s_w", "south culvert, west head", "culvert", 110, 48),
        Site("culv_s_e", "south culvert, east head", "culvert", 182, 30),
        Site("culv_c_w", "middle culvert, west head", "culvert", 120, 197),
        Site("culv_c_e", "middle culvert, east head", "culvert", 190, 184),
        Site("knoll", "firm knoll", "knoll", 68, 95),
        Site("turning", "tractor turning area", "ruts", 66, 228),
        Site("east_centre", "east field, centre", "field", 236, 138),
        Site("corner_se", "SE corner, trough", "trough", 286, 22),
        Site("bank_e", "east bank, crest", "bank", 281, 212),
    )
    return TerrainModel(
        name="maneuver",
        title="Manoeuvre on a muddy field",
        description=(
            "Fine-grained manoeuvre of an unmanned ground vehicle across a 300 m x 300 m "
            "agricultural field after heavy rain: a farm track along the west and north "
            "edges, a drainage ditch crossing the field from south to north that can only "
            "be crossed at three culverts, an impassable deep mud hole in the south-east, "
            "soft mud patches, tractor ruts in the north-west and an embankment slope "
            "along the east edge."
        ),
        sites=sites,
        factors={"track": 0.8, "firm": 1.0, "grass": 1.3, "culvert": 1.6, "slope": 1.8, "ruts": 2.0, "mud": 2.8},
        terrain_notes={
            "track": "compacted farm track",
            "firm": "firm, well-drained ground (knoll)",
            "grass": "wet grass over soft soil (the field's default)",
            "culvert": "crossing the drainage ditch over a culvert (slow, aligned approach)",
            "slope": "cross-slope on the embankment",
            "ruts": "deep tractor ruts",
            "mud": "soft mud, wheel slip",
        },
        default_terrain="grass",
        base_speed=3.0,
        max_length=140.0,
        seed=20180713,
        jitter=4.0,
        barriers=(
            Barrier(
                "drainage ditch",
                _DITCH,
                crossings=((146.0, 40.0), (155.8, 191.0), (162.8, 290.0)),
                crossing_terrain="culvert",
                tolerance=25.0,
            ),
        ),
        obstacles=(Area("deep mud hole", "impassable", _circle(226, 74, 27)),),
        areas=(
            Area("mud patch east", "mud", _circle(204, 126, 46, ry=36)),
            Area("mud patch west", "mud", _circle(88, 160, 30, ry=24)),
            Area("tractor ruts", "ruts", ((25, 195), (110, 200), (115, 262), (30, 268))),
            Area("east embankment", "slope", ((258, 95), (300, 95), (300, 262), (262, 262))),
            Area("knoll", "firm", _circle(68, 95, 40)),
        ),
        routes=(
            Route("farm track", "track", ("gate_sw", "track_w", "track_nw", "track_n_w", "track_n_e", "corner_ne")),
        ),
        coordinate_system=(
            "local metric: x east, y north, in metres, origin at the field's south-west corner"
        ),
        units={"x": "m", "y": "m", "weight": "s (traverse duration)", "length_m": "m"},
    )


# --------------------------------------------------------------------------------------
# Scenario 2: exploration — flood-risk shore between two rivers near Troyes, lon/lat
# --------------------------------------------------------------------------------------

#: Origin of the local frame (south-west corner of the mapped box) and the latitude of
#: the equirectangular projection used for lengths and planarity.
LON0, LAT0, LAT_REF = 4.00, 48.25, 48.29
_EARTH_R = 6371008.8  # mean Earth radius, m
_M_PER_DEG_LAT = _EARTH_R * math.pi / 180.0
_M_PER_DEG_LON = _M_PER_DEG_LAT * math.cos(math.radians(LAT_REF))


def _lonlat(x: float, y: float) -> Point:
    return (round(LON0 + x / _M_PER_DEG_LON, 5), round(LAT0 + y / _M_PER_DEG_LAT, 5))


def _local(lon: float, lat: float) -> Point:
    return ((lon - LON0) * _M_PER_DEG_LON, (lat - LAT0) * _M_PER_DEG_LAT)


def _km(*pts: tuple[float, float]) -> tuple[Point, ...]:
    return tuple((1000.0 * x, 1000.0 * y) for x, y in pts)


def _exploration_model() -> TerrainModel:
    k = 1000.0
    sites = (
        Site("staging", "Staging area, ring-road car park", "staging", 9.4 * k, 7.9 * k),
        Site("aulnes_e", "Pont des Aulnes, east end", "bridge", 7.6 * k, 7.6 * k),
        Site("aulnes_w", "Pont des Aulnes, west end", "bridge", 6.3 * k, 7.0 * k),
        Site("croix", "Carrefour de la Croix-Blanche", "crossroads", 10.1 * k, 5.5 * k),
        Site("noue_e", "Pont de la Noue, east end", "bridge", 9.0 * k, 3.9 * k),
        Site("noue_w", "Pont de la Noue, west end", "bridge", 7.7 * k, 3.2 * k),
        Site("pumping", "Les Grèves pumping station", "facility", 10.5 * k, 2.2 * k),
        Site("moulin_brule", "Ferme du Moulin-Brûlé, Pont du Moulin (east end)", "farm", 10.6 * k, 0.7 * k),
        Site("greves", "Les Grèves, riverside cottages", "hamlet", 7.0 * k, 5.7 * k),
        Site("digue_n", "Digue des Prés-Hauts, north end", "levee", 5.5 * k, 5.9 * k),
        Site("marais", "Le Petit Marais, observation point", "observation", 5.0 * k, 8.3 * k),
        Site("vernes", "Hameau des Vernes", "hamlet", 4.6 * k, 4.5 * k),
        Site("digue_s", "Digue du Moulin, south end (Pont du Moulin, west end)", "levee", 8.3 * k, 0.8 * k),
        Site("noues", "Ferme des Noues", "farm", 6.5 * k, 1.5 * k),
        Site("bouchard", "Champ Bouchard, field entrance", "field", 4.6 * k, 2.5 * k),
        Site("saules", "Bois des Saules, forest track", "wood", 2.7 * k, 1.3 * k),
        Site("rouge_e", "Pont Rouge, east end", "bridge", 3.3 * k, 4.1 * k),
        Site("rouge_w", "Pont Rouge, west end", "bridge", 2.0 * k, 4.7 * k),
        Site("passerelle_e", "Passerelle du Gué-Moreau, east end", "bridge", 3.9 * k, 7.3 * k),
        Site("passerelle_w", "Passerelle du Gué-Moreau, west end", "bridge", 2.7 * k, 7.8 * k),
        Site("bois_gras", "Carrefour du Bois-Gras", "crossroads", 1.3 * k, 6.4 * k),
        Site("cote", "Ferme de la Côte, hilltop", "farm", 0.9 * k, 3.4 * k),
    )
    seine = _km((10.6, 0.0), (9.2, 1.8), (8.3, 3.6), (7.4, 5.4), (6.9, 7.2), (6.2, 8.9))
    vanne = _km((0.0, 1.2), (1.8, 2.6), (2.6, 4.4), (3.1, 6.2), (3.4, 8.9))
    flood = _km(
        (10.9, 0.3), (9.6, 1.9), (8.7, 3.7), (7.8, 5.5), (7.3, 7.2), (6.7, 8.9),
        (4.3, 8.9), (4.9, 7.0), (5.3, 5.3), (6.0, 3.5), (7.1, 1.7), (8.0, 0.0),
    )
    return TerrainModel(
        name="exploration",
        title="Flood-risk exploration between the Seine and the Vanne",
        description=(
            "Coarse mapping for a damage-assessment mission on a flood-risk shore area "
            "south-west of a city (stylised on the area of Troyes, France): a river "
            "labelled the Seine flows from the south-east to the north across the east of "
            "the area, a second watercourse labelled the Vanne crosses the west; between "
            "them lie low meadows expected to be flooded, two gravel-pit ponds, levees, "
            "farms and hamlets. The Seine can only be crossed at three bridges, the Vanne "
            "at two; roads run "
            "along the east bank, over the bridges and on the western high ground."
        ),
        sites=sites,
        factors={
            "road": 0.6,
            "bridge": 0.8,
            "track": 1.0,
            "levee": 1.1,
            "field": 1.8,
            "woodland": 2.5,
            "flooded_meadow": 4.0,
        },
        terrain_notes={
            "road": "paved departmental or ring road",
            "bridge": "road leg that crosses a river on a bridge (speed-restricted)",
            "track": "farm or forest track",
            "levee": "track on top of a flood levee",
            "field": "cross-country over crop fields and pasture (the default)",
            "woodland": "riparian woodland",
            "flooded_meadow": "meadow in the expected flood zone (shallow water, soft ground)",
        },
        default_terrain="field",
        base_speed=8.0,
        max_length=3600.0,
        seed=20180714,
        jitter=60.0,
        barriers=(
            Barrier("Seine", seine, crossings=_km((10.02, 0.75), (8.3, 3.58), (6.95, 7.25)), crossing_terrain="bridge",
                    tolerance=250.0),
            Barrier("Vanne", vanne, crossings=_km((2.62, 4.42), (3.28, 7.55)), crossing_terrain="bridge",
                    tolerance=250.0),
        ),
        obstacles=(
            Area("gravel-pit pond south", "impassable", _circle(5900.0, 2650.0, 380.0)),
            Area("gravel-pit pond north", "impassable", _circle(6150.0, 4950.0, 300.0)),
        ),
        areas=(
            Area("expected flood zone", "flooded_meadow", flood),
            Area("Bois des Saules", "woodland", _km((1.6, 0.3), (3.6, 0.4), (3.9, 2.2), (2.2, 2.7))),
        ),
        routes=(
            Route("east-bank road", "road", ("moulin_brule", "pumping", "noue_e", "croix", "staging")),
            Route("ring road", "road", ("staging", "aulnes_e")),
            Route("northern road", "road", ("aulnes_w", "marais", "passerelle_e")),
            Route("western road", "road", ("passerelle_w", "bois_gras", "rouge_w", "cote")),
            Route("Vernes road", "road", ("noue_w", "vernes", "rouge_e")),
            Route("levee", "levee", ("digue_s", "noue_w", "greves", "digue_n", "aulnes_w")),
            Route("farm track", "track", ("noues", "bouchard", "saules")),
        ),
        coordinate_system=(
            "WGS 84 geographic (EPSG:4326): x = longitude, y = latitude, decimal degrees, "
            "5 decimals; lengths by an equirectangular projection about latitude 48.29"
        ),
        units={"x": "degrees east (longitude)", "y": "degrees north (latitude)",
               "weight": "s (traverse duration)", "length_m": "m"},
        to_stored=_lonlat,
        to_local=_local,
    )


MODELS: dict[str, Callable[[], TerrainModel]] = {
    "maneuver": _maneuver_model,
    "exploration": _exploration_model,
}

# --------------------------------------------------------------------------------------
# Geometry
# --------------------------------------------------------------------------------------


def _cross(ax: float, ay: float, bx: float, by: float) -> float:
    return ax * by - ay * bx


def _intersection(p: Point, q: Point, a: Point, b: Point) -> Point | None:
    """The point where segments pq and ab meet, or None (parallel segments: None)."""
    rx, ry = q[0] - p[0], q[1] - p[1]
    sx, sy = b[0] - a[0], b[1] - a[1]
    den = _cross(rx, ry, sx, sy)
    if abs(den) < 1e-12:
        return None
    wx, wy = a[0] - p[0], a[1] - p[1]
    t = _cross(wx, wy, sx, sy) / den
    u = _cross(wx, wy, rx, ry) / den
    if -1e-12 <= t <= 1 + 1e-12 and -1e-12 <= u <= 1 + 1e-12:
        return (p[0] + t * rx, p[1] + t * ry)
    return None


def _inside(pt: Point, poly: Sequence[Point]) -> bool:
    """Even-odd rule point-in-polygon."""
    x, y = pt
    inside = False
    n = len(poly)
    for i in range(n):
        (x1, y1), (x2, y2) = poly[i], poly[(i + 1) % n]
        if (y1 > y) != (y2 > y):
            xc = x1 + (y - y1) * (x2 - x1) / (y2 - y1)
            if xc > x:
                inside = not inside
    return inside


def _polyline_crossings(p: Point, q: Point, line: Sequence[Point]) -> list[Point]:
    out = []
    for a, b in zip(line, line[1:]):
        x = _intersection(p, q, a, b)
        if x is not None:
            out.append(x)
    return out


def _touches(p: Point, q: Point, poly: Sequence[Point]) -> bool:
    ring = list(poly) + [poly[0]]
    if _polyline_crossings(p, q, ring):
        return True
    return _inside(((p[0] + q[0]) / 2, (p[1] + q[1]) / 2), poly)


_SAMPLES = 30


def classify(model: TerrainModel, p: Point, q: Point, keys: tuple[str, str]) -> tuple[str | None, str]:
    """``(terrain, reason)`` of the segment ``p``-``q`` (local metres); terrain ``None``
    when the segment is blocked, the reason says why."""
    length = math.dist(p, q)
    if length > model.max_length:
        return None, f"longer than {model.max_length:g} m"
    for ob in model.obstacles:
        if _touches(p, q, ob.polygon):
            return None, f"crosses the {ob.name}"
    crossing = None
    for bar in model.barriers:
        for x in _polyline_crossings(p, q, bar.line):
            if min(math.dist(x, c) for c in bar.crossings) > bar.tolerance:
                return None, f"crosses the {bar.name} away from its crossings"
            crossing = bar.crossing_terrain
    if crossing is not None:
        return crossing, "crossing"
    for route in model.routes:
        for a, b in zip(route.keys, route.keys[1:]):
            if {a, b} == set(keys):
                return route.terrain, f"on the {route.name}"
    counts: dict[str, int] = {}
    for k in range(_SAMPLES):
        t = (k + 0.5) / _SAMPLES
        pt = (p[0] + t * (q[0] - p[0]), p[1] + t * (q[1] - p[1]))
        for area in model.areas:
            if _inside(pt, area.polygon):
                counts[area.terrain] = counts.get(area.terrain, 0) + 1
                break
    heavy = [c for c, n in counts.items() if 3 * n >= _SAMPLES]
    if heavy:
        return max(heavy, key=lambda c: model.factors[c]), "area"
    return model.default_terrain, "default"


# --------------------------------------------------------------------------------------
# Building
# --------------------------------------------------------------------------------------


def _positions(model: TerrainModel) -> tuple[list[Point], list[Point]]:
    """(stored coordinates, local metric coordinates) of the jittered sites."""
    rng = np.random.default_rng(model.seed)
    offsets = rng.uniform(-model.jitter, model.jitter, size=(len(model.sites), 2))
    stored, local = [], []
    for site, (dx, dy) in zip(model.sites, offsets.tolist()):
        x, y = site.x + dx, site.y + dy
        if model.to_stored is None:
            s = (round(x, 1), round(y, 1))
            loc = s
        else:
            s = model.to_stored(x, y)
            loc = model.to_local(*s)
        stored.append(s)
        local.append(loc)
    return stored, local


def _duration(model: TerrainModel, length_m: float, terrain: str) -> int:
    return max(1, int(round(length_m / model.base_speed * model.factors[terrain])))


def build(name: str) -> nx.Graph:
    """Build the scenario graph ``name`` from its terrain model (deterministic)."""
    model = MODELS[name]()
    n = len(model.sites)
    stored, local = _positions(model)
    for site, pt in zip(model.sites, local):
        for ob in model.obstacles:
            if _inside(pt, ob.polygon):
                raise AssertionError(f"{name}: site {site.key} lies in the {ob.name}")
    tri = Delaunay(np.array(local))
    cand: set[tuple[int, int]] = set()
    for simplex in tri.simplices.tolist():
        for i in range(3):
            a, b = simplex[i], simplex[(i + 1) % 3]
            cand.add((min(a, b), max(a, b)))
    edges: dict[tuple[int, int], dict] = {}
    spare: dict[tuple[int, int], dict] = {}
    for a, b in sorted(cand):
        terrain, _ = classify(model, local[a], local[b], (model.sites[a].key, model.sites[b].key))
        if terrain is None:
            continue
        length = round(math.dist(local[a], local[b]), 1)
        edges[(a, b)] = {"weight": _duration(model, length, terrain), "terrain": terrain, "length_m": length}
    G = nx.Graph()
    G.add_nodes_from(range(n))
    for (a, b), d in edges.items():
        G.add_edge(a, b, **d)
    if not nx.is_connected(G):
        raise AssertionError(f"{name}: the unblocked Delaunay edges do not connect the sites")
    # degree cap: drop the slowest removable edge of the busiest waypoint
    while True:
        over = [v for v in G if G.degree(v) > 5]
        if not over:
            break
        v = min(over, key=lambda v: (-G.degree(v), v))
        for u in sorted(G[v], key=lambda u: (-G[v][u]["weight"], u)):
            if G.degree(u) <= 2:
                continue
            d = G.edges[v, u]
            G.remove_edge(v, u)
            if nx.is_connected(G):
                spare[(min(u, v), max(u, v))] = d
                break
            G.add_edge(v, u, **d)
        else:
            raise AssertionError(f"{name}: cannot bring node {v} down to degree 5")
    # degree floor: give back the fastest spare edge
    for v in range(n):
        while G.degree(v) < 2:
            options = [(d["weight"], e) for e, d in spare.items() if v in e and G.degree(e[0] + e[1] - v) < 5]
            if not options:
                raise AssertionError(f"{name}: node {v} has fewer than 2 edges")
            _, e = min(options)
            G.add_edge(*e, **spare.pop(e))
    out = nx.Graph(name=model.name, scenario=model.name, title=model.title,
                   weight_unit="s", coordinates=model.coordinate_system, synthetic=True)
    for i, (site, (x, y)) in enumerate(zip(model.sites, stored)):
        out.add_node(str(i), label=site.label, kind=site.kind, x=x, y=y)
    for a, b in sorted((min(e), max(e)) for e in G.edges):
        out.add_edge(str(a), str(b), **G.edges[a, b])
    return out


def build_maneuver() -> nx.Graph:
    """The ``maneuver`` scenario graph (15 nodes)."""
    return build("maneuver")


def build_exploration() -> nx.Graph:
    """The ``exploration`` scenario graph (22 nodes)."""
    return build("exploration")


def make_card(name: str, G: nx.Graph) -> dict:
    """The scenario card (description, construction, units, sizes, hash) of ``G``."""
    from mustpass.graph import graph_hash

    model = MODELS[name]()
    degrees = [d for _, d in G.degree()]
    weights = [d["weight"] for *_, d in G.edges(data=True)]
    used: dict[str, int] = {}
    for *_, d in G.edges(data=True):
        used[d["terrain"]] = used.get(d["terrain"], 0) + 1
    return {
        "id": name,
        "title": model.title,
        "description": model.description,
        "provenance": (
            "Synthetic. The graphs used by Osanlou et al. (2018) were never published; this "
            "graph was built by mustpass from an invented terrain model. Waypoint names, "
            "watercourses, terrain areas, roads and obstacles are invented or stylised and "
            "do not describe real places; do not use it for navigation."
        ),
        "how_built": [
            f"{len(model.sites)} hand-placed waypoints, jittered by a uniform offset of at most "
            f"{model.jitter:g} m per axis (numpy default_rng seed {model.seed})",
            "candidate edges: Delaunay triangulation of the waypoints in local metres "
            "(scipy.spatial.Delaunay), so the graph is planar",
            f"blocked: edges longer than {model.max_length:g} m, edges crossing "
            + " or ".join(f"the {b.name}" for b in model.barriers)
            + " away from its " + "/".join(sorted({f"{b.crossing_terrain}s" for b in model.barriers}))
            + ", edges touching " + " or ".join(f"the {o.name}" for o in model.obstacles),
            "terrain of an edge: crossing class if it crosses a barrier at a crossing, else the "
            "declared route's class, else the slowest area class covering at least a third of "
            f"it, else {model.default_terrain!r}",
            "degree repair to 2..5 keeping the graph connected (drop the slowest edge of a node "
            "above 5, give back the fastest unblocked edge to a node below 2)",
            f"weight = max(1, round(length_m / {model.base_speed:g} m/s * factor[terrain]))",
        ],
        "builder": f"mustpass.scenarios.build.build_{name} (python -m mustpass.scenarios.build)",
        "seed": model.seed,
        "coordinate_system": model.coordinate_system,
        "units": model.units,
        "base_speed_m_s": model.base_speed,
        "terrain_factors": {c: {"factor": f, "edges": used.get(c, 0), "note": model.terrain_notes[c]}
                            for c, f in model.factors.items()},
        "nodes": G.number_of_nodes(),
        "edges": G.number_of_edges(),
        "directed": G.is_directed(),
        "degree": {"min": min(degrees), "max": max(degrees)},
        "weight": {"min": min(weights), "max": max(weights)},
        "node_attributes": ["label", "kind", "x", "y"],
        "edge_attributes": ["weight", "terrain", "length_m"],
        "graph_hash": graph_hash(G),
        "data_file": f"{name}.json",
    }


def render(name: str) -> dict[str, str]:
    """``{file name: text}`` of the data file and the card of scenario ``name``."""
    import tempfile

    from mustpass.io import write_graph

    G = build(name)
    with tempfile.TemporaryDirectory() as tmp:
        p = Path(tmp) / f"{name}.json"
        write_graph(G, p)
        graph_text = p.read_text(encoding="utf-8")
    card_text = json.dumps(make_card(name, G), indent=2, ensure_ascii=False) + "\n"
    return {f"{name}.json": graph_text, f"{name}.card.json": card_text}


def write_all(out_dir: str | Path = DATA_DIR) -> list[Path]:
    """Write every scenario's data file and card into ``out_dir``; returns the paths."""
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    paths = []
    for name in MODELS:
        for fname, text in render(name).items():
            p = out / fname
            p.write_text(text, encoding="utf-8")
            paths.append(p)
    return paths


def main(argv: Sequence[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog="python -m mustpass.scenarios.build", description=__doc__.splitlines()[0])
    ap.add_argument("--out", default=str(DATA_DIR), help="output folder (default: the package data folder)")
    ap.add_argument("--check", action="store_true", help="compare with the files in --out instead of writing")
    args = ap.parse_args(argv)
    if args.check:
        bad = []
        for name in MODELS:
            for fname, text in render(name).items():
                p = Path(args.out) / fname
                if not p.is_file() or p.read_text(encoding="utf-8") != text:
                    bad.append(str(p))
        for p in bad:
            print(f"differs: {p}")
        print("up to date" if not bad else f"{len(bad)} file(s) differ")
        return 1 if bad else 0
    for p in write_all(args.out):
        print(p)
    return 0


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
