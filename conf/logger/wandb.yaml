# TorchRL WandbLogger; offline by default (no network needed; `wandb sync` later)
defaults:
  - logger_schema
backend: wandb
project: torchrl_damac
offline: true
