"""Training and evaluation entry points: ``python -m training.train`` and ``python -m training.evaluate``."""
