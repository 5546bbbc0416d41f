"""Hyper-parameters of the probe networks, as saved in a model's ``config.json``.

:class:`ModelConfig` is the paper's network (``arch="paper"``, :class:`~mustpass.learn.nets.ProbeGCN`),
:class:`MPNNConfig` the message-passing one (``arch="mpnn"``, :class:`~mustpass.learn.nets.ProbeMPNN`);
:func:`model_config_from_dict` reads either back, and :data:`GENERAL_CONFIG` is the
network of the shipped general model.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass
from typing import Any

from mustpass.errors import ModelError
from mustpass.learn.features import DEFAULT_WALK, walk_starts

__all__ = ["ARCHS", "ModelConfig", "MPNNConfig", "model_config_from_dict", "GENERAL_CONFIG"]

#: Architecture names (``--arch``).
ARCHS = ("mpnn", "paper")


@dataclass
class ModelConfig:
    """Hyper-parameters of :class:`~mustpass.learn.nets.ProbeGCN` (paper §5.5 where it says).

    Attributes
    ----------
    hidden:
        Output width of each graph convolution (the paper does not give widths;
        three layers of 64).
    dropout:
        Drop probability between the flattened convolutions and the output layer
        (paper: 0.1).
    bn_momentum:
        PyTorch ``BatchNorm1d`` momentum. The paper's TensorFlow decay 0.9 means
        ``running = 0.9 running + 0.1 batch``; PyTorch writes the same update as
        ``running = (1 - momentum) running + momentum batch``, so momentum 0.1.
    weight_scaling:
        How edge costs enter the adjacency (:mod:`mustpass.learn.features`):
        ``"w_min/w"``, the only rule implemented, recorded for the model's config.
    """

    hidden: tuple[int, ...] = (64, 64, 64)
    dropout: float = 0.1
    bn_momentum: float = 0.1
    weight_scaling: str = "w_min/w"

    arch = "paper"

    def to_dict(self) -> dict[str, Any]:
        d = {"arch": self.arch, **asdict(self)}
        d["hidden"] = list(self.hidden)
        return d

    @classmethod
    def from_dict(cls, d: dict[str, Any]) -> ModelConfig:
        known = {k: d[k] for k in ("hidden", "dropout", "bn_momentum", "weight_scaling") if k in d}
        if "hidden" in known:
            known["hidden"] = tuple(int(h) for h in known["hidden"])
        return cls(**known)


@dataclass
class MPNNConfig:
    """Hyper-parameters of :class:`~mustpass.learn.nets.ProbeMPNN`.

    Attributes
    ----------
    hidden:
        Width of every node and arc embedding.
    layers:
        Message-passing rounds. Without attention blocks, at least the hop diameter
        of the graphs it is meant for (maneuver 5, exploration 7), so the start hears
        about every node; the attention blocks reach every terminal in one step.
    conv:
        ``"gine"`` (GINEConv, sum of ``ReLU(h_u + e_uv)``), ``"gatv2"`` or
        ``"transformer"`` (attention with the arc embedding, 4 heads).
    dropout:
        Drop probability inside the residual blocks and the head.
    attention:
        Blocks of :class:`~mustpass.learn.nets.TerminalAttention` (every node attends to the remaining
        terminals with a bias learnt from their distances), spread evenly between the
        rounds; 0: message passing only.
    tour:
        Add the walk-heuristic features of :func:`~mustpass.learn.features.node_features`
        (nearest-neighbour walks from every node, local-search walks from the start's
        neighbours).
    walk:
        The start heuristics of those local-search walks
        (:data:`~mustpass.learn.features.WALKS`). New models take
        :data:`~mustpass.learn.features.DEFAULT_WALK`; a model saved before the
        choice existed reads ``"nearest"``, the heuristic it was trained with.
    """

    hidden: int = 64
    layers: int = 6
    conv: str = "gine"
    dropout: float = 0.0
    attention: int = 2
    tour: bool = True
    walk: str = DEFAULT_WALK

    arch = "mpnn"

    def to_dict(self) -> dict[str, Any]:
        return {"arch": self.arch, **asdict(self)}

    @classmethod
    def from_dict(cls, d: dict[str, Any]) -> MPNNConfig:
        known = {k: d[k] for k in ("hidden", "layers", "conv", "dropout", "attention", "tour", "walk") if k in d}
        known.setdefault("walk", "nearest")  # saved before the choice: the one heuristic there was
        walk_starts(known["walk"])
        return cls(**known)


def model_config_from_dict(d: dict[str, Any]) -> ModelConfig | MPNNConfig:
    """The config of a model's ``config.json["model"]``; no ``arch`` key: ``paper`` (old models)."""
    arch = d.get("arch", "paper")
    if arch == "paper":
        return ModelConfig.from_dict(d)
    if arch == "mpnn":
        return MPNNConfig.from_dict(d)
    raise ModelError(f"unknown architecture {arch!r}; known: {', '.join(ARCHS)}")


#: The network of the shipped general model (:data:`mustpass.learn.store.GENERAL_DIR`).
GENERAL_CONFIG = MPNNConfig(hidden=48, layers=4, conv="gine", dropout=0.0, attention=1, tour=True)
