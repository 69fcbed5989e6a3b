"""Test-wide settings."""

import torch

# The networks here are tiny: one thread is fastest, and avoids oversubscribing the machine's cores.
torch.set_num_threads(1)
