"""GraphML and JSON (node-link) files, the two formats that keep every attribute."""

from __future__ import annotations

import json
import xml.etree.ElementTree as ET
from pathlib import Path
from typing import Any

import networkx as nx

from mustpass.errors import GraphFormatError

from ._common import EdgeAccumulator, apply_directed, check_weight, collapse, read_text

__all__ = ["read_graphml", "write_graphml", "read_json", "write_json"]

#: Peak memory per byte of file (measured on rome99 written in each format: GraphML
#: 27, JSON 14; rounded up).
_GRAPHML_FACTOR = 45
_JSON_FACTOR = 30

# GraphML can only hold scalars; other values are written as JSON text and the names
# of those attributes are listed in these graph attributes, so that reading decodes them.
_JSON_KEYS = {"graph": "mustpass_json_graph_attrs", "node": "mustpass_json_node_attrs", "edge": "mustpass_json_edge_attrs"}
_SCALARS = (str, int, float, bool)


def _plain(value: Any) -> Any:
    """numpy scalars -> Python scalars; everything else unchanged."""
    if hasattr(value, "item") and not isinstance(value, _SCALARS) and getattr(value, "ndim", 1) == 0:
        return value.item()
    return value


def _json_default(value: Any) -> Any:
    if hasattr(value, "tolist"):
        return value.tolist()
    if isinstance(value, (set, frozenset, tuple)):
        return list(value)
    raise TypeError(f"cannot write {type(value).__name__} value {value!r} to JSON")


def _encode_attrs(d: dict, encoded: set[str]) -> dict:
    out = {}
    for k, v in d.items():
        v = _plain(v)
        if v is None:
            continue
        if isinstance(v, _SCALARS):
            out[str(k)] = v
        else:
            out[str(k)] = json.dumps(v, default=_json_default)
            encoded.add(str(k))
    return out


def _decode_attrs(d: dict, names: list[str]) -> None:
    for k in names:
        if k in d and isinstance(d[k], str):
            try:
                d[k] = json.loads(d[k])
            except ValueError:
                pass


def _finish(G: nx.Graph, path: Path, fmt: str, directed: bool | None, weight: str, duplicates: str) -> nx.Graph:
    """Collapse multigraphs / convert directedness, validate weights, set graph attrs."""
    want_directed = G.is_directed() if directed is None else bool(directed)
    G.graph["dropped_self_loops"] = 0
    G.graph["merged_duplicates"] = 0
    if G.is_multigraph() or (G.is_directed() and not want_directed):
        H = collapse(G, directed=want_directed, duplicates=duplicates, weight=weight, path=path)
    else:
        for u, v, d in G.edges(data=True):
            if weight in d:
                check_weight(d[weight], u, v, path, None)
        loops = list(nx.selfloop_edges(G))
        G.remove_edges_from(loops)
        G.graph["dropped_self_loops"] = len(loops)
        H = apply_directed(G, want_directed, duplicates, weight)
    if not H.graph.get("name"):
        H.graph["name"] = path.stem
    H.graph["format"] = fmt
    return H


# --------------------------------------------------------------------------------------
# GraphML
# --------------------------------------------------------------------------------------


def read_graphml(path, *, directed: bool | None = None, weight: str = "weight", duplicates: str = "min") -> nx.Graph:
    """Read GraphML through networkx; node ids are strings, attributes kept as stored.

    Attributes that :func:`write_graph` had to store as JSON text (lists such as
    ``required``, ``pos`` pairs) are decoded. Parallel edges of a multigraph are
    merged by the ``duplicates`` rule.
    """
    path = Path(path)
    read_text(path, _GRAPHML_FACTOR)  # existence, readability, emptiness, size
    try:
        G = nx.read_graphml(path, node_type=str)
    except ET.ParseError as exc:
        line = exc.position[0] if getattr(exc, "position", None) else None
        raise GraphFormatError(f"not valid GraphML XML: {exc}", path=path, line=line) from None
    except RecursionError:
        raise GraphFormatError("not readable GraphML: nested too deeply", path=path) from None
    except (nx.NetworkXError, KeyError, ValueError, TypeError, IndexError, AttributeError, OverflowError) as exc:
        raise GraphFormatError(f"not valid GraphML: {exc}", path=path) from None
    except LookupError as exc:  # after KeyError, IndexError: an XML declaration naming an unknown encoding
        raise GraphFormatError(f"not valid GraphML XML: {exc}", path=path) from None
    for domain, key in _JSON_KEYS.items():
        raw = G.graph.pop(key, None)
        if not raw:
            continue
        try:
            names = json.loads(raw)
        except ValueError:
            continue
        if domain == "graph":
            _decode_attrs(G.graph, names)
        elif domain == "node":
            for _, d in G.nodes(data=True):
                _decode_attrs(d, names)
        else:
            for *_, d in G.edges(data=True):
                _decode_attrs(d, names)
    return _finish(G, path, "graphml", directed, weight, duplicates)


def write_graphml(G: nx.Graph, path) -> None:
    """Write GraphML. Non-scalar attribute values are stored as JSON text (decoded again
    by :func:`read_graph`); ``None`` values are skipped."""
    H = G.__class__()
    enc: dict[str, set[str]] = {"graph": set(), "node": set(), "edge": set()}
    H.graph.update(_encode_attrs(G.graph, enc["graph"]))
    H.add_nodes_from((str(n), _encode_attrs(d, enc["node"])) for n, d in G.nodes(data=True))
    if G.is_multigraph():
        H.add_edges_from(
            (str(u), str(v), k, _encode_attrs(d, enc["edge"])) for u, v, k, d in G.edges(keys=True, data=True)
        )
    else:
        H.add_edges_from((str(u), str(v), _encode_attrs(d, enc["edge"])) for u, v, d in G.edges(data=True))
    for domain, names in enc.items():
        if names:
            H.graph[_JSON_KEYS[domain]] = json.dumps(sorted(names))
    nx.write_graphml(H, path)  # one key per (name, type): ints stay ints


# --------------------------------------------------------------------------------------
# JSON node-link
# --------------------------------------------------------------------------------------


def _node_id(x: Any, path: Path) -> str:
    if isinstance(x, str):
        return x
    if isinstance(x, bool) or x is None or isinstance(x, (dict,)):
        raise GraphFormatError(f"node id {x!r} is not a string or number", path=path)
    if isinstance(x, float) and x.is_integer():
        x = int(x)
    if isinstance(x, list):
        x = tuple(x)
    return str(x)


def read_json(path, *, directed: bool | None = None, weight: str = "weight", duplicates: str = "min") -> nx.Graph:
    """Read a node-link JSON document (as written by :func:`write_graph` or networkx's
    ``node_link_data``; the edge list may be called ``links`` or ``edges``).

    Non-string node ids (numbers) become strings. Duplicate links are merged by the
    ``duplicates`` rule, self-loops dropped and counted.
    """
    path = Path(path)
    text = read_text(path, _JSON_FACTOR)
    try:
        data = json.loads(text)
    except json.JSONDecodeError as exc:
        raise GraphFormatError(f"not valid JSON: {exc.msg}", path=path, line=exc.lineno) from None
    except RecursionError:
        raise GraphFormatError("not readable JSON: nested too deeply", path=path) from None
    except ValueError as exc:  # an integer of more than 4300 digits
        raise GraphFormatError(f"not readable JSON: {exc}", path=path) from None
    del text
    try:
        return _node_link_graph(data, path, directed, weight, duplicates)
    except RecursionError:  # ids or attributes nested too deeply to compare or print
        raise GraphFormatError("not readable JSON: values nested too deeply", path=path) from None


def _node_link_graph(data: Any, path: Path, directed: bool | None, weight: str, duplicates: str) -> nx.Graph:
    if not isinstance(data, dict) or "nodes" not in data:
        raise GraphFormatError("not a node-link document (no 'nodes' list)", path=path)
    links = data.get("links", data.get("edges"))
    if links is None:
        raise GraphFormatError("not a node-link document (no 'links' or 'edges' list)", path=path)
    nodes = data["nodes"]
    if not isinstance(nodes, list) or not isinstance(links, list):
        raise GraphFormatError("'nodes' and 'links' must be lists", path=path)
    file_directed = bool(data.get("directed", False))
    want_directed = file_directed if directed is None else bool(directed)
    G: nx.Graph = nx.DiGraph() if want_directed else nx.Graph()
    graph_attrs = data.get("graph", {})
    if isinstance(graph_attrs, dict):
        G.graph.update(graph_attrs)
    elif isinstance(graph_attrs, list):  # very old networkx wrote a list of pairs
        try:
            G.graph.update(dict(graph_attrs))
        except (TypeError, ValueError):
            raise GraphFormatError("'graph' must be an object", path=path) from None
    G.graph["dropped_self_loops"] = 0
    G.graph["merged_duplicates"] = 0
    original: dict[str, Any] = {}
    for k, nd in enumerate(nodes):
        if not isinstance(nd, dict) or "id" not in nd:
            raise GraphFormatError(f"node #{k} has no 'id'", path=path)
        attrs = {a: b for a, b in nd.items() if a != "id"}
        name = _node_id(nd["id"], path)
        if name in original and original[name] != nd["id"]:
            raise GraphFormatError(
                f"node ids {original[name]!r} and {nd['id']!r} are both {name!r} as strings", path=path
            )
        original[name] = nd["id"]
        G.add_node(name, **attrs)
    acc = EdgeAccumulator(want_directed, duplicates, weight, path)
    for k, ed in enumerate(links):
        if not isinstance(ed, dict) or "source" not in ed or "target" not in ed:
            raise GraphFormatError(f"link #{k} needs 'source' and 'target'", path=path)
        u = _node_id(ed["source"], path)
        v = _node_id(ed["target"], path)
        attrs = {a: b for a, b in ed.items() if a not in ("source", "target", "key")}
        w = attrs.pop(weight, None)
        if u == v:
            check_weight(w, u, v, path, None)
            acc.self_loops += 1
            G.add_node(u)
            continue
        G.add_nodes_from((u, v))
        acc.add(u, v, w, None, attrs)
        if want_directed and not file_directed:  # an undirected edge read as two arcs
            acc.add(v, u, w, None, dict(attrs))
    acc.fill(G)
    if not G.graph.get("name"):
        G.graph["name"] = path.stem
    G.graph["format"] = "json"
    return G


def write_json(G: nx.Graph, path) -> None:
    """Write a node-link JSON document (``links`` key; readable by networkx's
    ``node_link_graph(data, edges="links")``)."""
    data: dict[str, Any] = {
        "directed": G.is_directed(),
        "multigraph": G.is_multigraph(),
        "graph": {str(k): _plain(v) for k, v in G.graph.items()},
        "nodes": [{"id": _plain(n), **{str(k): _plain(v) for k, v in d.items()}} for n, d in G.nodes(data=True)],
    }
    if G.is_multigraph():
        data["links"] = [
            {"source": _plain(u), "target": _plain(v), "key": _plain(k), **{str(a): _plain(b) for a, b in d.items()}}
            for u, v, k, d in G.edges(keys=True, data=True)
        ]
    else:
        data["links"] = [
            {"source": _plain(u), "target": _plain(v), **{str(a): _plain(b) for a, b in d.items()}}
            for u, v, d in G.edges(data=True)
        ]
    text = json.dumps(data, default=_json_default, indent=1)
    Path(path).write_text(text + "\n", encoding="utf-8")
