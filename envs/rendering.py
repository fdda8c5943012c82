"""The env's frames: a MuJoCo renderer and its camera, made at the first frame.

:class:`FrameRenderer` draws the fidelity's model as the control loop has it: the scene
brought up to the loop's contacts and swings (``Fidelity.sync_scene``), the SRB fidelity's
massless legs drawn as rods. The camera ``"follow"`` tracks the free body from the side
and behind (facing the surface on a wall; from the side where the terrain has faces);
``"fixed"`` looks at where the episode started. The renderer holds GL handles: a pickled or
copied env leaves it behind and a copy makes its own.
"""

from __future__ import annotations

import numpy as np

__all__ = ["FrameRenderer"]

LEG_RGBA = np.array([0.85, 0.85, 0.85, 1.0], dtype=np.float32)
"""The colour of a drawn massless leg."""
LEG_WIDTH = 0.012
"""The radius of a drawn massless leg (m)."""


class FrameRenderer:
    """``frame(fidelity, loop, swing, surface, terrain) -> (height, width, 3) uint8``."""

    def __init__(self, frame: tuple[int, int], camera: str):
        self.width, self.height = frame
        self.camera_mode = camera
        self._renderer = None
        self._camera = None
        self._terrain_uploaded = False

    def terrain_changed(self) -> None:
        """A new relief was drawn into the model: upload it before the next frame."""
        self._terrain_uploaded = False

    def __getstate__(self) -> dict:
        state = self.__dict__.copy()
        state["_renderer"] = state["_camera"] = None
        state["_terrain_uploaded"] = False
        return state

    def _camera_for(self, model, origin, surface, terrain):
        import mujoco

        cam = mujoco.MjvCamera()
        if self.camera_mode == "follow":  # keeps the trunk in view as it moves
            cam.type = mujoco.mjtCamera.mjCAMERA_TRACKING
            # the free body (a model file's trunk has the file's name: Spot's is "body")
            cam.trackbodyid = int(model.jnt_bodyid[0])
        else:  # looks at where the episode started
            cam.type = mujoco.mjtCamera.mjCAMERA_FREE
            cam.lookat[:] = origin
        cam.distance = 2.5 if self.camera_mode == "follow" else 4.0
        cam.elevation = -20.0
        # from the side and behind on the ground; facing the surface on a wall; from the
        # side, in front of them, where the terrain has faces (a wall ahead at +x)
        cam.azimuth = 120.0 if abs(surface.normal[2]) > 0.5 else 30.0
        if len(terrain.planes):
            cam.azimuth, cam.elevation, cam.distance = 80.0, -10.0, 3.0
        return cam

    def frame(self, fidelity, loop, swing, surface, terrain) -> np.ndarray:
        import mujoco

        model, data = fidelity.model, fidelity.data
        if self._renderer is None:
            self._renderer = mujoco.Renderer(model, self.height, self.width)
            self._camera = self._camera_for(model, loop.origin, surface, terrain)
        if not self._terrain_uploaded:  # the GPU copy of the relief drawn at reset
            hfield = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_HFIELD, "terrain")
            if hfield >= 0:
                mujoco.mjr_uploadHField(model, self._renderer._mjr_context, hfield)
            self._terrain_uploaded = True
        fidelity.sync_scene(loop.contact, swing)
        self._renderer.update_scene(data, camera=self._camera)
        scene = self._renderer.scene
        for hip, foot in fidelity.leg_segments():  # massless legs, drawn as rods
            if scene.ngeom >= scene.maxgeom:
                break
            geom = scene.geoms[scene.ngeom]
            zero = np.zeros(3)
            mujoco.mjv_initGeom(
                geom, mujoco.mjtGeom.mjGEOM_CAPSULE, zero, zero, np.zeros(9), LEG_RGBA
            )
            mujoco.mjv_connector(geom, mujoco.mjtGeom.mjGEOM_CAPSULE, LEG_WIDTH, hip, foot)
            scene.ngeom += 1
        return self._renderer.render().copy()

    def close(self) -> None:
        if self._renderer is not None:
            self._renderer.close()
            self._renderer = None
            self._camera = None
