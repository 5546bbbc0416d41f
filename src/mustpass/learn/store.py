"""Model directories: writing a trained network with its config, and reading it back.

A model directory, as :func:`mustpass.learn.train` and
:func:`mustpass.learn.train_general` write it (:func:`save_model`)::

    model.safetensors   weights (and, for ``paper``, batch-norm statistics and Â)
    config.json         architecture, hyper-parameters, graph id/hash/node order,
                        dataset card hash, metrics (val and test, the rules and the
                        baseline on the same samples, the fresh held-out instances)
    curves.csv          train loss/accuracy (means over the steps since the last row; at
                        most 50 rows an epoch), val loss/top-1/top-3 where evaluated
                        (general models: also val top-1 on the roots, and a row at step 0)
    tb/                 the same curves as TensorBoard events
    loss.png accuracy.png   train and val curves, exponential smoothing 0.8 (paper appendix)

:func:`load_model` reads one back for a graph, refusing any other graph unless the
model serves any graph (``"scope": "any graph"``, as the shipped general model in
:data:`GENERAL_DIR` does; :func:`load_general` reads that one without a graph).
"""

from __future__ import annotations

import json
import os
from pathlib import Path
from typing import Any, Sequence

import networkx as nx
import torch

from mustpass._json import read_json
from mustpass.errors import ModelError
from mustpass.graph import CompiledGraph, graph_hash
from mustpass.learn.config import ModelConfig, MPNNConfig, model_config_from_dict
from mustpass.learn.curves import CURVES_FILE, plot_curves, write_curves
from mustpass.learn.inputs import resolve_device
from mustpass.learn.nets import build_net
from mustpass.learn.probe import GeneralProbeModel, ProbeModel

__all__ = ["MODEL_FORMAT", "MODEL_FORMAT_VERSION", "WEIGHTS_FILE", "CONFIG_FILE", "GENERAL_DIR", "GENERAL_NAME",
           "SCOPE", "model_path", "save_model", "read_model_dir", "load_net", "load_model", "general_model",
           "load_general"]

MODEL_FORMAT = "mustpass.learn/probe-gcn"
MODEL_FORMAT_VERSION = 2  # 2: "model.arch" (absent in 1: paper), metrics per side
WEIGHTS_FILE = "model.safetensors"
CONFIG_FILE = "config.json"
#: The shipped general model.
GENERAL_DIR = Path(__file__).resolve().with_name("models") / "general"
#: ``load_model(GENERAL_NAME, G)`` loads it.
GENERAL_NAME = "general"
#: ``config.json["scope"]`` of a model that serves any graph.
SCOPE = "any graph"


def model_path(model_dir: str | os.PathLike[str]) -> Path:
    """The directory a model argument names: :data:`GENERAL_DIR` for ``"general"``
    (write ``./general`` for a directory of that name), else ``model_dir`` itself."""
    return GENERAL_DIR if str(model_dir) == GENERAL_NAME else Path(model_dir)


def save_model(out_dir: str | os.PathLike[str], net: torch.nn.Module, config: dict[str, Any],
               curves: Sequence[dict[str, Any]] = ()) -> None:
    """Write a model directory: ``model.safetensors``, ``config.json``, ``curves.csv``,
    ``loss.png`` and ``accuracy.png`` (the last three when ``curves`` is not empty)."""
    from safetensors.torch import save_file

    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    state = {k: v.detach().cpu().contiguous() for k, v in net.state_dict().items()}
    save_file(state, str(out / WEIGHTS_FILE))
    (out / CONFIG_FILE).write_text(json.dumps(config, indent=1) + "\n", encoding="utf-8")
    if curves:
        write_curves(out / CURVES_FILE, curves)
        plot_curves(curves, out)


def read_model_dir(model_dir: str | os.PathLike[str]) -> tuple[dict[str, Any], Path]:
    """``(config, weights file)`` of a model directory; :class:`ModelError` when it is not one."""
    d = Path(model_dir)
    if not d.is_dir():
        raise ModelError(f"{d}: no such model directory")
    cfile, wfile = d / CONFIG_FILE, d / WEIGHTS_FILE
    for f in (cfile, wfile):
        if not f.is_file():
            raise ModelError(f"{d}: not a model directory (no {f.name}); train one with mustpass.learn.train")
    config = read_json(cfile, ModelError)
    if not isinstance(config, dict) or config.get("format") != MODEL_FORMAT:
        raise ModelError(f"{cfile}: not a {MODEL_FORMAT} config")
    return config, wfile


def load_net(config: ModelConfig | MPNNConfig, n_nodes: int, wfile: Path,
             device: str | torch.device | None = None) -> torch.nn.Module:
    """A network of ``config`` with the weights of ``wfile`` (strictly matched), on ``device``."""
    from safetensors import SafetensorError
    from safetensors.torch import load_file

    try:
        state = load_file(str(wfile))
    except (SafetensorError, OSError, ValueError) as exc:
        raise ModelError(f"{wfile}: unreadable weights ({exc})") from None
    net = build_net(config, n_nodes)
    try:
        net.load_state_dict(state, strict=True)
    except RuntimeError as exc:
        raise ModelError(f"{wfile}: weights do not match config.json ({str(exc).splitlines()[0]})") from None
    if device is not None:
        net.to(resolve_device(device))
    return net


def load_model(model_dir: str | os.PathLike[str], graph: nx.Graph | CompiledGraph,
               device: str | torch.device | None = None) -> ProbeModel:
    """The :class:`ProbeModel` of a model directory written by :func:`~mustpass.learn.train`, for ``graph``.

    Reads both architectures, and model directories of format 1 (before ``arch``
    was recorded: ``paper``). ``model_dir="general"`` is the general model shipped
    with the package (:data:`GENERAL_DIR`; write ``./general`` for a
    directory of that name): it, and any model directory whose config says
    ``"scope": "any graph"``, serves every graph. The model comes back ready to answer
    (:meth:`ProbeModel.warm_up`: its inference kernels loaded).

    Raises
    ------
    ModelError
        ``model_dir`` is not a model directory (missing or malformed ``config.json``
        or ``model.safetensors``), or ``graph`` is not the graph a per-graph model was
        trained on (its :func:`mustpass.graph.graph_hash` differs).
    """
    d = model_path(model_dir)
    config, wfile = read_model_dir(d)
    if config.get("scope") == SCOPE:
        model = general_model(config, wfile, device)
        model.warm_up()
        return model
    cfile = d / CONFIG_FILE
    try:
        g = config["graph"]
        want, gid, node_ids, n = str(g["hash"]), str(g.get("id", "")), tuple(str(v) for v in g["nodes"]), int(config["n_nodes"])
        mc = model_config_from_dict(config["model"])
    except (KeyError, TypeError, ValueError) as exc:
        raise ModelError(f"{cfile}: malformed config ({type(exc).__name__}: {exc})") from None
    nxg = graph.source if isinstance(graph, CompiledGraph) else graph
    if nxg is None:
        raise ModelError("load_model needs the networkx graph (a CompiledGraph without its source cannot be hashed)")
    got = graph_hash(nxg)
    if got != want:
        raise ModelError(f"{d}: the model was trained on graph {gid!r} (hash {want[:12]}…); "
                         f"the given graph's hash is {got[:12]}…; train a model for this graph")
    model = ProbeModel(load_net(mc, n, wfile, device), node_ids, want, gid, mc, config)
    model.warm_up()
    return model


def general_model(config: dict[str, Any], wfile: Path, device: str | torch.device | None = None) -> GeneralProbeModel:
    """The :class:`GeneralProbeModel` of a general model's ``config.json`` and weights."""
    mc = model_config_from_dict(config.get("model") or {})
    if not isinstance(mc, MPNNConfig):
        raise ModelError(f"{wfile.parent}: a general model needs the mpnn architecture, not {mc.arch!r}")
    return GeneralProbeModel(load_net(mc, 0, wfile, device), (), "", SCOPE, mc, config)


def load_general(model_dir: str | os.PathLike[str] = GENERAL_DIR,
                 device: str | torch.device | None = None) -> GeneralProbeModel:
    """The general model of ``model_dir`` (default: the shipped one), for any graph.

    ``load_model(model_dir, G)`` gives the same; this one needs no graph and refuses
    a per-graph model. Raises :class:`ModelError` when ``model_dir`` is not a model
    directory or its model is bound to one graph (no ``"scope": "any graph"``).
    """
    config, wfile = read_model_dir(model_dir)
    if config.get("scope") != SCOPE:
        raise ModelError(f"{model_dir}: a per-graph model, not a general one; load it with load_model(DIR, G)")
    return general_model(config, wfile, device)
