"""Metrics to Weights & Biases: off by default, offline on request, never a network
unless ``wandb.mode=online``."""

from __future__ import annotations

from pathlib import Path

from omegaconf import DictConfig, OmegaConf


def start(cfg: DictConfig, run_dir: Path, name: str):
    """A wandb run writing into ``run_dir``, or None when ``cfg.wandb.mode`` is disabled."""
    if cfg.wandb.mode == "disabled":
        return None
    import wandb

    return wandb.init(mode=cfg.wandb.mode, project=cfg.wandb.project, dir=str(run_dir), name=name,
                      config=OmegaConf.to_container(cfg, resolve=True), reinit="finish_previous")
