"""warehouse-marl: multi-agent reinforcement learning for the Robotic Warehouse, built on TorchRL."""

__version__ = "0.1.0"
