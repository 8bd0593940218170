"""chrono_marl.torchrl is optional: without torch it fails to import with a message saying what
to install, and the rest of the package imports as before."""

import importlib
import sys

import pytest


def test_torchrl_module_without_torch_names_what_to_install(monkeypatch):
    # A None entry in sys.modules makes `import torch` raise ImportError, torch installed or not.
    monkeypatch.setitem(sys.modules, "torch", None)
    monkeypatch.delitem(sys.modules, "chrono_marl.torchrl", raising=False)
    with pytest.raises(ImportError, match="needs torch, tensordict and torchrl.*requirements-clients.txt"):
        importlib.import_module("chrono_marl.torchrl")
    import chrono_marl

    assert chrono_marl.vector_env(2, task=4).reset(seed=0).shape == (2, 3, 17)
