"""Print the composed config as a tree (and keep a copy in the run folder)."""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path

import rich
import rich.syntax
import rich.tree
from lightning.pytorch.utilities import rank_zero_only
from omegaconf import DictConfig, OmegaConf

FIRST_FIELDS = ("data", "model", "callbacks", "logger", "trainer", "paths", "extras")


@rank_zero_only
def print_config_tree(
    cfg: DictConfig,
    print_order: Sequence[str] = FIRST_FIELDS,
    resolve: bool = False,
    save_to_file: bool = False,
) -> None:
    """Print ``cfg`` as a rich tree, the fields of ``print_order`` first.

    Args:
        cfg: the composed config.
        print_order: top-level fields to print first, in this order.
        resolve: resolve interpolations before printing.
        save_to_file: also write the tree to ``<paths.output_dir>/config_tree.log``.
    """
    tree = rich.tree.Tree("CONFIG", style="dim", guide_style="dim")
    fields = [f for f in print_order if f in cfg]
    fields += [f for f in cfg if f not in fields]
    for field in fields:
        branch = tree.add(field, style="dim", guide_style="dim")
        value = cfg[field]
        text = (
            OmegaConf.to_yaml(value, resolve=resolve)
            if isinstance(value, DictConfig)
            else str(value)
        )
        branch.add(rich.syntax.Syntax(text, "yaml"))
    rich.print(tree)
    if save_to_file:
        with open(Path(cfg.paths.output_dir, "config_tree.log"), "w") as file:
            rich.print(tree, file=file)
