# no TorchRL logger (train.csv / eval.csv and the figures are still written)
defaults:
  - logger_schema
backend: none
