"""The training example learns: a short run of examples/random_search.py."""

import importlib.util
import pathlib

EXAMPLE = pathlib.Path(__file__).resolve().parents[1] / "examples" / "random_search.py"


def test_random_search_improves_a_linear_policy_on_vector_env():
    spec = importlib.util.spec_from_file_location("random_search", EXAMPLE)
    rs = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(rs)
    history = rs.train(iterations=60, log=lambda _: None)
    # Zero weights stand still (-91.8 on these episodes); 60 iterations reached -40.6 when the
    # example was written (its docstring). Standing still or random actions stay below -90.
    assert history[0] < -90
    assert history[-1] > -50, history
    assert history[-1] > history[0] + 40, history
