"""uavswarm: multi-UAV coverage path planning with reinforcement learning on TorchRL."""

import os

# torchrl logs every storage initialisation at INFO level; keep the console for results.
os.environ.setdefault("RL_LOGGING_LEVEL", "WARNING")

__version__ = "0.1.0"
