"""One PyBullet physics client, so several worlds live in one process.

Like ``pybullet_utils.bullet_client.BulletClient``: every pybullet function
reached through a ``Sim`` gets this client's ``physicsClientId``, so the real
world and the robot's mind's eye never see each other's bodies. Always
``DIRECT``: this project runs headless.
"""

from __future__ import annotations

import functools
import inspect
from typing import Any

import pybullet
import pybullet_data


class Sim:
    """A headless PyBullet world; ``sim.loadURDF(...)`` calls pybullet on this client only."""

    def __init__(self, timestep: float = 1.0 / 240.0, gravity: float = -9.81) -> None:
        self.client: int = pybullet.connect(pybullet.DIRECT)
        self.timestep = timestep
        self.textures: dict[str, int] = {}
        """Texture ids by file, so that a texture is loaded once per world."""
        pybullet.setAdditionalSearchPath(pybullet_data.getDataPath(), physicsClientId=self.client)
        pybullet.setGravity(0.0, 0.0, gravity, physicsClientId=self.client)
        pybullet.setTimeStep(timestep, physicsClientId=self.client)

    def __getattr__(self, name: str) -> Any:
        # Reached only on a name's first use: the bound function is then kept on the
        # instance, so that the many calls a frame makes cost no lookup.
        attribute = getattr(pybullet, name)
        if inspect.isbuiltin(attribute):
            attribute = functools.partial(attribute, physicsClientId=self.client)
        self.__dict__[name] = attribute
        return attribute

    @property
    def connected(self) -> bool:
        return self.client >= 0 and pybullet.isConnected(physicsClientId=self.client)

    def close(self) -> None:
        """Disconnect; safe to call twice."""
        if self.client >= 0:
            if pybullet.isConnected(physicsClientId=self.client):
                pybullet.disconnect(physicsClientId=self.client)
            self.client = -1
            for name in [n for n, a in vars(self).items() if isinstance(a, functools.partial)]:
                del self.__dict__[name]  # bound to the old client id, which pybullet reuses

    def __enter__(self) -> Sim:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    def __del__(self) -> None:
        try:
            self.close()
        except Exception:  # interpreter shutdown: pybullet may be gone
            pass
