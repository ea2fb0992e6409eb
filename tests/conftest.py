"""Shared test set-up: one intra-op thread (the CI machine has 2 shared cores; more threads are slower)."""
import torch

torch.set_num_threads(1)
