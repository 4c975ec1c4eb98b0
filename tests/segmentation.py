"""Test helpers: which geom MuJoCo draws at every pixel, to tell occluded objects from seen ones."""

import mujoco
import numpy as np
import numpy.typing as npt

from ivr_pin.sim import JOINT_SPHERES, World


def object_geoms(model: mujoco.MjModel) -> dict[str, int]:
    """The visible geom of each joint sphere and of both targets, by name."""
    geoms = {}
    for name in JOINT_SPHERES:
        body = model.body("arm/" + name).id
        (visual,) = [
            g
            for g in range(model.ngeom)
            if model.geom_bodyid[g] == body and model.geom_group[g] < 3
        ]
        geoms[name] = visual
    geoms["sphere"] = model.geom("sphere").id
    geoms["box"] = model.geom("box").id
    return geoms


def geom_ids(
    renderer: mujoco.Renderer, world: World, camera: str, only: int | None = None
) -> npt.NDArray[np.int32]:
    """The geom seen at every pixel (-1: none); with ``only``, that geom drawn alone.

    ``renderer`` must have segmentation rendering enabled.
    """
    option = mujoco.MjvOption()
    saved = world.model.geom_group.copy()
    if only is not None:
        world.model.geom_group[:] = 5
        world.model.geom_group[only] = 0
        option.geomgroup[:] = [1, 0, 0, 0, 0, 0]
    try:
        renderer.update_scene(world.data, camera=camera, scene_option=option)
        ids = renderer.render()
    finally:
        world.model.geom_group[:] = saved
    geoms: npt.NDArray[np.int32] = np.where(
        ids[..., 1] == int(mujoco.mjtObj.mjOBJ_GEOM), ids[..., 0], -1
    ).astype(np.int32)
    return geoms
