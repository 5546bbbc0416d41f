"""Deprecated: the data pipeline's sub-commands live in :mod:`mustpass.cli.data`.

``mustpass generate | label | dataset`` are unchanged; this module re-exports their
functions for code that imported them from here, and warns.
"""

from __future__ import annotations

import warnings

from mustpass.cli.data import LARGE_GRAPH_NODES, cmd_dataset, cmd_generate, cmd_label
from mustpass.cli.data import register as add_subcommands

__all__ = ["add_subcommands", "cmd_generate", "cmd_label", "cmd_dataset", "LARGE_GRAPH_NODES"]

warnings.warn("mustpass.data.cli is deprecated: the sub-commands live in mustpass.cli.data "
              "(add_subcommands is mustpass.cli.data.register)", DeprecationWarning, stacklevel=2)
