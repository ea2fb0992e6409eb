# TorchRL MLFlowLogger (torchrl.record.loggers.get_logger): a local MLflow file store in mlruns/ (`mlflow ui
# --backend-store-uri <run dir>/mlruns`); an optional extra: pip install "torchrl_damac[mlflow]" (videos,
# train.log_video, also need torchcodec)
defaults:
  - logger_schema
backend: mlflow
