"""gwtool's Gymnasium environments, registered when gwtool is imported (as Gymnasium packages do).

`import gwtool` stays cheap: when Gymnasium is already imported the ids are registered at once,
otherwise right after Gymnasium's own import finishes (a post-import hook on `gymnasium`), so
`import gwtool; import gymnasium; gymnasium.make("gwtool/Guidewire-v0")` works in either order.
"""

from __future__ import annotations

import importlib.abc
import importlib.util
import sys
from typing import Any

NAMESPACE = "gwtool"
ENVIRONMENTS = {  # id -> entry point
    "gwtool/Guidewire-v0": "gwtool.env.env:GuidewireEnv",  # ends episodes at max_steps itself: no TimeLimit
    "gwtool/ToyGoalSide-v0": "gwtool.agent.toy:ToyGoalSideEnv",  # seconds-to-learn pixel env for tests
}


def register_envs() -> None:
    """Register every gwtool environment id with Gymnasium (once)."""
    # Gymnasium is imported by now (the hook runs after its import): this import costs nothing.
    from gymnasium.envs.registration import register, registry

    for env_id, entry_point in ENVIRONMENTS.items():
        if env_id not in registry:
            register(id=env_id, entry_point=entry_point)


def registered_ids() -> list[str]:
    """The gwtool ids Gymnasium knows (ours and any registered in the gwtool namespace, e.g. by tests)."""
    from gymnasium.envs.registration import registry

    return sorted(i for i in registry if i.startswith(NAMESPACE + "/"))


class _AfterImport(importlib.abc.Loader):
    """Wraps Gymnasium's loader: executes the module, then registers gwtool's ids."""

    def __init__(self, loader: Any) -> None:
        self._loader = loader

    def create_module(self, spec):
        return self._loader.create_module(spec)

    def exec_module(self, module) -> None:
        self._loader.exec_module(module)
        register_envs()

    def __getattr__(self, name: str) -> Any:  # resources, is_package, ... of the real loader
        return getattr(self._loader, name)


class _GymnasiumHook(importlib.abc.MetaPathFinder):
    """Finds `gymnasium` through the other finders and wraps its loader (once)."""

    def find_spec(self, name, path=None, target=None):
        if name != "gymnasium":
            return None
        sys.meta_path.remove(self)
        spec = importlib.util.find_spec(name)
        if spec is not None and spec.loader is not None:
            spec.loader = _AfterImport(spec.loader)
        return spec


def register_on_import() -> None:
    """Register now if Gymnasium is loaded, else as soon as it is."""
    if "gymnasium" in sys.modules:
        register_envs()
    elif not any(isinstance(f, _GymnasiumHook) for f in sys.meta_path):
        sys.meta_path.insert(0, _GymnasiumHook())
