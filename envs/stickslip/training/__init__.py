"""Training and evaluation entry points: ``python -m stickslip.training.train`` and ``python -m stickslip.training.evaluate``."""
