"""Lambda for other simulators' environments, each in its own module, each simulator optional.

* :mod:`.vmas`: VMAS tasks inside TorchRL's ``VmasEnv`` (``pip install "torchrl_damac[vmas]"``).

Importing this package imports no simulator; a module raises an ``ImportError`` that says what to install
only when its simulator is needed.
"""
