"""The training-client tests: one torch thread, so the runs are repeatable and share the machine."""

import pathlib

import pytest
import torch

EXAMPLES = pathlib.Path(__file__).resolve().parents[1] / "examples"


@pytest.fixture(autouse=True)
def one_thread():
    torch.set_num_threads(1)
