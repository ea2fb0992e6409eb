# TorchRL TensorboardLogger (torchrl.record.loggers.get_logger): event files under torchrl_logs/<name>/;
# an optional extra: pip install "torchrl_damac[tensorboard]" (videos, train.log_video, also need moviepy)
defaults:
  - logger_schema
backend: tensorboard
