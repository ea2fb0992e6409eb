"""The training app: typed config, builders, the loop (plain Python) and the Hydra entry point."""
from .config import AlgoConfig, EnvConfig, LoggerConfig, RunConfig, TrainConfig
from .loop import Trainer

__all__ = ["AlgoConfig", "EnvConfig", "LoggerConfig", "RunConfig", "TrainConfig", "Trainer"]
