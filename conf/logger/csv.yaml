# TorchRL CSVLogger under the run directory (train.csv / eval.csv are written in any case)
defaults:
  - logger_schema
backend: csv
