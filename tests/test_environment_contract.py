"""The Environment contract (planning.planner.Environment): both environments implement what
the episode loops call."""

import inspect

from planning.planner import Environment
from planning.simulation import SimulatedEnvironment
from planning.world import load_world

METHODS = ("world_model", "execute", "final_summary")


def test_the_simulated_environment_is_an_environment():
    env = SimulatedEnvironment(load_world("eight-cups"), 0)
    assert isinstance(env, Environment)
    assert not env.done and env.total_reward == 0.0


def test_the_drake_environment_has_the_contract_methods():
    """Without building a Drake world (slow): the class has the methods with the contract's
    parameters, and its constructor sets `done` and `total_reward`."""
    from sessions.drake_env import DrakeEnvironment

    for name in METHODS:
        ours = inspect.signature(getattr(Environment, name))
        theirs = inspect.signature(getattr(DrakeEnvironment, name))
        assert list(theirs.parameters) == list(ours.parameters), name
    source = inspect.getsource(DrakeEnvironment)
    assert "self.done =" in source and "self.total_reward =" in source


def test_a_class_without_the_contract_is_not_an_environment():
    class NotOne:
        def world_model(self):
            return None

    assert not isinstance(NotOne(), Environment)
