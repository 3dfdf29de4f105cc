"""Task registry keyed by MetaWorld names. Add a task with one line: `"<name>": <module>.<TaskClass>,`."""

from __future__ import annotations

from robocot_jax.envs.tasks import button, door, drawer, faucet, soccer, window
from robocot_jax.envs.tasks.base import Task

TASKS: dict[str, type[Task]] = {
    "drawer-open-v3": drawer.DrawerOpen,
    "drawer-close-v3": drawer.DrawerClose,
    "button-press-topdown-v3": button.ButtonPressTopdown,
    "window-open-v3": window.WindowOpen,
    "window-close-v3": window.WindowClose,
    "faucet-open-v3": faucet.FaucetOpen,
    "faucet-close-v3": faucet.FaucetClose,
    "door-open-v3": door.DoorOpen,
    "door-close-v3": door.DoorClose,
    "soccer-v3": soccer.Soccer,
}

# The paper's 10 tasks (RoboCoT); `envs.check --tasks paper10` runs the registered ones.
PAPER10 = ("drawer-open-v3", "drawer-close-v3", "window-open-v3", "window-close-v3", "faucet-open-v3",
           "faucet-close-v3", "door-open-v3", "door-close-v3", "button-press-topdown-v3", "soccer-v3")


def get_task(name: str) -> Task:
    """The registered task `name`; an unknown name raises listing the supported ones."""
    if name not in TASKS:
        raise ValueError(f"unknown task {name!r}; supported: {sorted(TASKS)}")
    return TASKS[name]()
