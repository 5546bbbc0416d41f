"""Bundled scenario graphs: ``maneuver`` (15 nodes) and ``exploration`` (22 nodes).

The paper (Osanlou et al., §2 and §5.2) evaluates on two terrain graphs that were
never published; these are synthetic, documented stand-ins built by
:mod:`mustpass.scenarios.build` from an explicit terrain model (Delaunay candidate
edges, rivers / ditch crossings, obstacles, terrain classes, degree repair). Each
graph is undirected and connected, node ids are ``"0".."n-1"``, nodes carry
``label``, ``kind``, ``x``, ``y``; edges carry ``weight`` (integer traverse duration
in seconds), ``terrain`` and ``length_m``. Each has a card (:func:`scenario_card`)
with its description, construction, units, sizes and graph hash
(:func:`mustpass.graph.graph_hash`, re-exported here).

Example::

    from mustpass.scenarios import scenario, resolve_graph, graph_hash
    G = scenario("exploration")            # networkx Graph, 22 nodes
    H = resolve_graph("roads.graphml")     # not a scenario name: read the file
    graph_hash(G) == scenario_card("exploration")["graph_hash"]
"""

from __future__ import annotations

import json
import os
from pathlib import Path
from typing import Any

import networkx as nx

from mustpass.errors import GraphFormatError
from mustpass.graph import graph_hash
from mustpass.io import read_graph

__all__ = ["scenario", "scenario_names", "scenario_card", "scenario_path", "graph_hash", "resolve_graph"]

DATA_DIR = Path(__file__).resolve().with_name("data")
_NAMES = ("maneuver", "exploration")


def scenario_names() -> list[str]:
    """The names of the bundled scenarios."""
    return list(_NAMES)


def _key(name: Any) -> str | None:
    """The scenario name ``name`` denotes (case and surrounding blanks ignored), or None."""
    if not isinstance(name, str):
        return None
    k = name.strip().lower()
    return k if k in _NAMES else None


def _known(name: Any) -> str:
    k = _key(name)
    if k is None:
        raise GraphFormatError(f"unknown scenario {name!r}; scenarios: {', '.join(_NAMES)}")
    return k


def scenario_path(name: str) -> Path:
    """The node-link JSON file of scenario ``name``."""
    return DATA_DIR / f"{_known(name)}.json"


def scenario(name: str, **read_kwargs) -> nx.Graph:
    """Scenario ``name`` as a fresh networkx ``Graph``, read with the project's reader.

    ``read_kwargs`` go to :func:`mustpass.io.read_graph` (``weight``, ``directed``,
    ``duplicates``); ``format`` may only be ``None`` or ``"json"``.
    """
    key = _known(name)
    fmt = read_kwargs.pop("format", None)
    if fmt is not None and str(fmt).strip().lower().lstrip(".") not in ("json", "node-link", "node_link"):
        raise GraphFormatError(
            f"scenario {key!r} is a bundled node-link JSON graph; format {fmt!r} does not apply"
        )
    return read_graph(DATA_DIR / f"{key}.json", "json", **read_kwargs)


def scenario_card(name: str) -> dict:
    """The card of scenario ``name``: id, description, construction, units, node and
    edge counts, degree and weight ranges, coordinate system, graph hash, provenance."""
    path = DATA_DIR / f"{_known(name)}.card.json"
    return json.loads(path.read_text(encoding="utf-8"))


def resolve_graph(spec, **read_kwargs) -> nx.Graph:
    """A scenario name gives that scenario; anything else is read as a graph file.

    A bare scenario name (``"maneuver"``, ``"exploration"``; case ignored) wins over a
    file of the same name in the working directory: write ``./maneuver`` for the
    file. Other specs go to :func:`mustpass.io.read_graph` with ``read_kwargs``
    (``format``, ``weight``, ``directed``, ``duplicates``), whose errors pass
    through unchanged for existing files. A spec that is neither an existing file
    nor a scenario name raises :class:`GraphFormatError` saying both and listing
    the scenario names.
    """
    if not isinstance(spec, (str, os.PathLike)):
        raise GraphFormatError(f"a graph is a file path or a scenario name, got {type(spec).__name__}")
    if _key(spec) is not None:
        return scenario(spec, **read_kwargs)
    p = Path(spec)
    if p.exists():
        return read_graph(p, **read_kwargs)
    try:  # a path that is not there may still name a file pair (Li's .cnode/.cedge stem)
        return read_graph(p, **read_kwargs)
    except GraphFormatError:
        raise GraphFormatError(
            f"{str(spec)!r} is neither an existing graph file nor a scenario name; "
            f"scenarios: {', '.join(_NAMES)}"
        ) from None
