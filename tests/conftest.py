import os
import sys

import pytest
import torch

# Tests import the reference-driving helpers (tests/rware_reference.py) as a plain module.
sys.path.insert(0, os.path.dirname(__file__))

# Two cores: keep torch from oversubscribing them when pytest runs in parallel with other work.
torch.set_num_threads(min(2, torch.get_num_threads()))


def pytest_collection_modifyitems(config, items):
    if torch.cuda.is_available():
        return
    skip_gpu = pytest.mark.skip(reason="needs a CUDA device")
    for item in items:
        if "gpu" in item.keywords:
            item.add_marker(skip_gpu)
