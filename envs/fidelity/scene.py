"""The scene both fidelities share: light, floor, the wall of section V-C, a free trunk."""

from __future__ import annotations

import mujoco
import numpy as np

from so3loco.controller import BodyState, Robot, Surface
from so3loco.controller.terrain import HeightField

__all__ = [
    "new_spec",
    "dress",
    "add_surfaces",
    "add_terrain",
    "set_terrain",
    "ELEVATION_SCALE",
    "add_trunk",
    "collision_planes",
    "set_trunk_state",
    "trunk_state",
    "bad_state_count",
]

_BAD_WARNINGS = (
    mujoco.mjtWarning.mjWARN_BADQPOS,
    mujoco.mjtWarning.mjWARN_BADQVEL,
    mujoco.mjtWarning.mjWARN_BADQACC,
)


MAX_FRAME = (1920, 1080)
"""The largest rendered frame, (width, height): the offscreen buffer's size."""


def new_spec(physics_dt: float, integrator) -> mujoco.MjSpec:
    """An empty spec: radians, the time step, the integrator, an offscreen buffer of
    :data:`MAX_FRAME`, and a gradient skybox (visual only)."""
    spec = mujoco.MjSpec()
    spec.compiler.degree = False  # every angle in this project is in radians
    spec.option.integrator = integrator
    dress(spec, physics_dt)
    return spec


def dress(spec: mujoco.MjSpec, physics_dt: float) -> None:
    """What every scene adds to a spec (a new one, or a robot's model file): the time step,
    the offscreen buffer, the skybox and the light."""
    spec.option.timestep = physics_dt
    spec.visual.global_.offwidth, spec.visual.global_.offheight = MAX_FRAME
    spec.add_texture(
        name="sky",
        type=mujoco.mjtTexture.mjTEXTURE_SKYBOX,
        builtin=mujoco.mjtBuiltin.mjBUILTIN_GRADIENT,
        rgb1=[0.45, 0.6, 0.8],
        rgb2=[0.05, 0.05, 0.1],
        width=256,
        height=1536,
    )
    spec.worldbody.add_light(
        pos=[0, 0, 6], dir=[0, 0, -1], type=mujoco.mjtLightType.mjLIGHT_DIRECTIONAL
    )


def _has_wall(surface: Surface) -> bool:
    """A surface other than the floor is built as a wall whose face is its plane."""
    return not np.allclose(surface.normal, (0.0, 0.0, 1.0))


def add_surfaces(spec: mujoco.MjSpec, surface: Surface, friction: float = 1.0) -> None:
    """The floor plane and, for the wall, a 10 m box whose face is the surface's plane.

    The floor carries a 0.5 m checker (visual only), so a camera that follows the robot shows
    it moving.
    """
    world = spec.worldbody
    spec.add_texture(
        name="grid",
        type=mujoco.mjtTexture.mjTEXTURE_2D,
        builtin=mujoco.mjtBuiltin.mjBUILTIN_CHECKER,
        rgb1=[0.55, 0.6, 0.65],
        rgb2=[0.75, 0.8, 0.85],
        width=256,
        height=256,
        mark=mujoco.mjtMark.mjMARK_EDGE,
        markrgb=[0.3, 0.3, 0.3],
    )
    grid = spec.add_material(name="grid", texrepeat=[2.0, 2.0], texuniform=True)
    grid.textures[mujoco.mjtTextureRole.mjTEXROLE_RGB] = "grid"
    world.add_geom(
        name="floor",
        type=mujoco.mjtGeom.mjGEOM_PLANE,
        size=[0, 0, 0.05],
        material="grid",
        friction=[friction, 0.005, 0.0001],
    )
    if _has_wall(surface):
        _add_face(spec, "wall", np.asarray(surface.origin, dtype=float), surface.normal, friction)


def _add_face(spec, name: str, point, normal, friction: float, solref=None) -> None:
    """A 10 m box behind the vertical plane through ``point`` facing ``normal``: its face is
    the plane, its thin x side turned onto the normal (a box is symmetric, so ±x needs no
    turn)."""
    n = np.asarray(normal, dtype=float)
    yaw = float(np.mod(np.arctan2(n[1], n[0]), np.pi))
    spec.worldbody.add_geom(
        name=name,
        type=mujoco.mjtGeom.mjGEOM_BOX,
        size=[0.05, 5.0, 5.0],
        pos=(np.asarray(point, dtype=float) - 0.05 * n + np.array([0.0, 0.0, 5.0])).tolist(),
        quat=[float(np.cos(0.5 * yaw)), 0.0, 0.0, float(np.sin(0.5 * yaw))],
        rgba=[0.7, 0.7, 0.6, 1],
        friction=[friction, 0.005, 0.0001],
        **({} if solref is None else {"solref": list(solref)}),
    )


ELEVATION_SCALE = 1.5
"""The height fields' elevation range (m): MuJoCo stores elevations as fractions of it."""

FLOOR_DROP = 0.005
"""How far the floor plane sits below a height field's zero level (m)."""


def add_terrain(
    spec: mujoco.MjSpec, terrain, friction: float = 1.0, solref: tuple | None = None
) -> None:
    """A MuJoCo height field geom "terrain" on the floor for a :class:`HeightField` (its grid
    points are MuJoCo's; row 0 at the grid's lowest y); a 10 m box for each of the terrain's
    ``planes`` (a wall meeting the floor), its face on the plane; nothing for a flat terrain.

    ``solref``: the contact's (time constant, damping ratio); give the feet's. MuJoCo mixes
    the two geoms' values, and with its default 0.02 s a loaded foot sinks below its own
    radius into the field, where the side walls of the cells' prisms catch it as it swings
    uphill (on slopes the hind feet dragged and the quadruped stalled).
    """
    for i, (*n, d) in enumerate(np.asarray(terrain.planes, dtype=float)):
        n = np.asarray(n)
        _add_face(spec, f"terrain_face_{i}", d * n, n, friction, solref)
        # the scene's light points down, past a vertical face: one more lights it
        spec.worldbody.add_light(
            pos=(d * n + 3.0 * n + np.array([0.0, 0.0, 2.0])).tolist(),
            dir=(-n + np.array([0.0, 0.0, -0.5])).tolist(),
            type=mujoco.mjtLightType.mjLIGHT_DIRECTIONAL,
            diffuse=[0.5, 0.5, 0.5],
        )
    if not isinstance(terrain, HeightField):
        return
    # the floor plane drops below the field's zero level so the two do not z-fight in a
    # frame; off the grid the ground is then that much lower than the terrain's 0
    floor = spec.geom("floor")
    if floor is not None:
        floor.pos = [0.0, 0.0, -FLOOR_DROP]
    n_rows, n_cols = terrain.heights.shape
    x_min, x_max, y_min, y_max = terrain.extent
    spec.add_hfield(
        name="terrain",
        size=[0.5 * (x_max - x_min), 0.5 * (y_max - y_min), ELEVATION_SCALE, 0.05],
        nrow=n_rows,
        ncol=n_cols,
        userdata=np.zeros(n_rows * n_cols).tolist(),
    )
    spec.worldbody.add_geom(
        name="terrain",
        type=mujoco.mjtGeom.mjGEOM_HFIELD,
        hfieldname="terrain",
        pos=[0.5 * (x_min + x_max), 0.5 * (y_min + y_max), 0.0],
        rgba=[0.62, 0.58, 0.5, 1],
        friction=[friction, 0.005, 0.0001],
        **({} if solref is None else {"solref": list(solref)}),
    )


def set_terrain(model: mujoco.MjModel, terrain) -> None:
    """Write a :class:`HeightField`'s elevations into the model's height field (same grid);
    nothing for a flat terrain."""
    if not isinstance(terrain, HeightField):
        return
    if terrain.heights.max() > ELEVATION_SCALE:
        raise ValueError(
            f"terrain {terrain.name!r} rises to {terrain.heights.max():.3f} m, above the "
            f"height field's range of {ELEVATION_SCALE} m"
        )
    hid = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_HFIELD, "terrain")
    size = int(model.hfield_nrow[hid] * model.hfield_ncol[hid])
    if terrain.heights.size != size:
        raise ValueError(f"terrain grid has {terrain.heights.size} points, the model's {size}")
    adr = int(model.hfield_adr[hid])
    model.hfield_data[adr : adr + size] = terrain.heights.ravel() / ELEVATION_SCALE


def collision_planes(surface: Surface, terrain=None) -> np.ndarray:
    """The planes of what :func:`add_surfaces` and :func:`add_terrain` build, as rows
    ``(n, d)`` of ``n·x = d`` (``(k, 4)``): the floor, the wall's face (the surface's plane),
    and the terrain's faces."""
    planes = [(0.0, 0.0, 1.0, 0.0)]
    if _has_wall(surface):
        n = np.asarray(surface.normal, dtype=float)
        planes.append((*n.tolist(), float(n @ np.asarray(surface.origin, dtype=float))))
    if terrain is not None:
        planes += [tuple(row) for row in np.asarray(terrain.planes, dtype=float).tolist()]
    return np.array(planes)


def add_trunk(spec: mujoco.MjSpec, robot: Robot, mass: float):
    """A free body named "trunk" of ``mass`` and the robot's inertia, COM at its origin."""
    trunk = spec.worldbody.add_body(name="trunk", pos=[0, 0, 0])
    trunk.add_freejoint(name="root")
    trunk.explicitinertial = True
    trunk.mass = mass
    trunk.inertia = list(robot.inertia)
    trunk.ipos = [0.0, 0.0, 0.0]  # the COM is the body origin (MjSpec would not zero it)
    trunk.iquat = [1.0, 0.0, 0.0, 0.0]
    trunk.add_geom(
        name="trunk",
        type=mujoco.mjtGeom.mjGEOM_BOX,
        size=[0.5 * s for s in robot.body_size],
        rgba=[0.2, 0.4, 0.8, 1],
        contype=1,
        conaffinity=0,
    )
    return trunk


def set_trunk_state(data: mujoco.MjData, state: BodyState, com=None) -> None:
    """Write ``state`` into the trunk's free joint (qvel: world v, body-frame w).

    ``com (3,)``: where the state's point (the robot's centre of mass at its standing pose)
    sits in the trunk frame, when not at the trunk's origin: the origin is then
    ``p − R c`` and moves at ``v − R (w × c)``."""
    R = np.ascontiguousarray(state.R, dtype=float)
    p, v = np.asarray(state.p, dtype=float), np.asarray(state.v, dtype=float)
    if com is not None:
        p = p - R @ com
        v = v - R @ np.cross(state.w, com)
    data.qpos[0:3] = p
    quat = np.empty(4)
    mujoco.mju_mat2Quat(quat, R.ravel())
    data.qpos[3:7] = quat
    data.qvel[0:3] = v
    data.qvel[3:6] = state.w


def trunk_state(data: mujoco.MjData, com=None) -> BodyState:
    """The trunk's free-joint state as a :class:`BodyState` (copies); with ``com`` (trunk
    frame) the state of that point, ``p + R c`` moving at ``v + R (w × c)``."""
    R = np.empty(9)
    mujoco.mju_quat2Mat(R, data.qpos[3:7])
    R = R.reshape(3, 3)
    w, p, v = data.qvel[3:6].copy(), data.qpos[0:3].copy(), data.qvel[0:3].copy()
    if com is not None:
        p = p + R @ com
        v = v + R @ np.cross(w, com)
    return BodyState(R, w, p, v)


def tree_inertia(model: mujoco.MjModel, data: mujoco.MjData, root: int) -> np.ndarray:
    """The inertia ``(3, 3)`` (world frame) of the tree rooted at ``root`` (a body whose
    parent is the world) about its COM ``data.subtree_com[root]``: MuJoCo's composite
    rigid-body inertia ``crb`` (``mj_crb``, after ``mj_comPos``), ``(xx, yy, zz, xy, xz, yz)``
    as a matrix."""
    mujoco.mj_crb(model, data)
    xx, yy, zz, xy, xz, yz = data.crb[root][:6]
    return np.array([[xx, xy, xz], [xy, yy, yz], [xz, yz, zz]])


def bad_state_count(data: mujoco.MjData) -> int:
    """How often MuJoCo found a non-finite or huge state; it then resets the data itself."""
    return sum(int(data.warning[w].number) for w in _BAD_WARNINGS)
