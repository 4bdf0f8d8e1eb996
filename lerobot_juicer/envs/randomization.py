"""Domain randomization for sim-to-real studies: lighting, colours and camera pose, redrawn per reset.

The ranges follow ScalingUp's sim-to-real set-up where it gives them: headlight diffuse 0.2–0.5 and
ambient 0.3–0.6, the front camera moved up to ±0.1 / 0.2 / 0.1 m (x / y / z, scaled with the layout)
and its vertical field of view drawn in 35–50°.

It edits the compiled model in place from the values saved at construction, so every reset starts
from the nominal scene. The draws come from a stream of their own (`seeding.purpose_rng`), so a seed
reproduces them and switching randomization on leaves the layout of every seed as it was.
"""

from __future__ import annotations

from dataclasses import dataclass

import mujoco
import numpy as np


@dataclass
class DomainRandomization:
    lighting: bool = False  # light intensity ×[0.6, 1.4] and a position jitter
    colors: bool = False  # every geom's colour jittered ±0.15 per channel (textures keep their pattern)
    camera_jitter: float = 0.0  # metres of camera position noise (orientation follows)
    camera_rotation_deg: float = 0.0  # degrees of camera orientation noise about a random axis
    # The front camera: a uniform offset of up to these metres per world axis, and a field of view
    # drawn uniformly in `front_fovy` (degrees); None keeps the scene's.
    front_offset: tuple[float, float, float] = (0.0, 0.0, 0.0)
    front_fovy: tuple[float, float] | None = None

    @property
    def enabled(self) -> bool:
        return (
            self.lighting
            or self.colors
            or self.camera_jitter > 0
            or self.camera_rotation_deg > 0
            or any(v > 0 for v in self.front_offset)
            or self.front_fovy is not None
        )


HEADLIGHT_DIFFUSE = (0.2, 0.5)
HEADLIGHT_AMBIENT = (0.3, 0.6)


class DomainRandomizer:
    def __init__(self, model: mujoco.MjModel, config: DomainRandomization):
        self.model, self.config = model, config
        self._light_diffuse = model.light_diffuse.copy()
        self._light_pos = model.light_pos.copy()
        self._geom_rgba = model.geom_rgba.copy()
        self._mat_rgba = model.mat_rgba.copy()
        self._cam_pos = model.cam_pos.copy()
        self._cam_quat = model.cam_quat.copy()
        self._cam_fovy = model.cam_fovy.copy()
        self._front = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_CAMERA, "front")

    def apply(self, rng: np.random.Generator) -> None:
        m, c = self.model, self.config
        if not c.enabled:
            return
        if c.lighting:
            m.light_diffuse[:] = np.clip(self._light_diffuse * rng.uniform(0.6, 1.4, (m.nlight, 1)), 0, 1)
            m.light_pos[:] = self._light_pos + rng.normal(0, 0.1, self._light_pos.shape)
            m.vis.headlight.diffuse[:] = rng.uniform(*HEADLIGHT_DIFFUSE)
            m.vis.headlight.ambient[:] = rng.uniform(*HEADLIGHT_AMBIENT)
        if c.colors:
            m.geom_rgba[:, :3] = np.clip(
                self._geom_rgba[:, :3] + rng.uniform(-0.15, 0.15, (m.ngeom, 3)), 0, 1
            )
            m.mat_rgba[:, :3] = np.clip(self._mat_rgba[:, :3] + rng.uniform(-0.15, 0.15, (m.nmat, 3)), 0, 1)
        if c.camera_jitter > 0:
            m.cam_pos[:] = self._cam_pos + rng.normal(0, c.camera_jitter, self._cam_pos.shape)
        if c.camera_rotation_deg > 0:
            for i in range(m.ncam):
                axis = rng.normal(size=3)
                axis /= np.linalg.norm(axis)
                angle = np.deg2rad(rng.uniform(-c.camera_rotation_deg, c.camera_rotation_deg))
                dq = np.concatenate([[np.cos(angle / 2)], np.sin(angle / 2) * axis])
                out = np.zeros(4)
                mujoco.mju_mulQuat(out, self._cam_quat[i], dq)
                m.cam_quat[i] = out
        if self._front >= 0 and any(v > 0 for v in c.front_offset):
            base = m.cam_pos[self._front] if c.camera_jitter > 0 else self._cam_pos[self._front]
            m.cam_pos[self._front] = base + rng.uniform(-1, 1, 3) * np.asarray(c.front_offset)
        if self._front >= 0 and c.front_fovy is not None:
            m.cam_fovy[self._front] = rng.uniform(*c.front_fovy)
