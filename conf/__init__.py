"""Hydra configs of the training app, shipped as the package torchrl_damac.conf."""
