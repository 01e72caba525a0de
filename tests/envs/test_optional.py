"""A missing optional package is one line naming the pip command (simulated with a None in sys.modules)."""

import sys

import pytest

from ilkit.envs import make_env
from ilkit.errors import IlkitError


@pytest.mark.parametrize("env, module, extra", [
    ("metaworld/push-v3", "metaworld", "metaworld"),
    ("lunarlander", "Box2D", "box2d"),
    ("pusht", "gym_pusht", "pusht"),
])
def test_missing_extra_names_the_pip_command(monkeypatch, env, module, extra):
    monkeypatch.setitem(sys.modules, module, None)  # makes `import module` raise ImportError
    with pytest.raises(IlkitError) as e:
        make_env(env)
    message = str(e.value)
    assert f"pip install 'ilkit[{extra}]'" in message and env in message and "\n" not in message
