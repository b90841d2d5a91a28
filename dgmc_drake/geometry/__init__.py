"""Scenes and obstacles (thesis Sec. 2.10.2, 5.3.1): the YAML scene format (`load_scene`), a scene in
Drake's `SceneGraph` with signed distances to the vehicle (`SceneWorld`), and clearance constraints
for DMOC programs (`add_clearance_constraints`)."""

from dgmc_drake.geometry.constraints import ClearanceConstraints, ClearanceEvaluator, add_clearance_constraints
from dgmc_drake.geometry.meshes import heightmap_height, shape_mesh
from dgmc_drake.geometry.scene import Beacon, Obstacle, Scene, SceneError, Shape, State, builtin_scenes, load_scene
from dgmc_drake.geometry.world import Proximity, SceneWorld

__all__ = ["Beacon", "ClearanceConstraints", "ClearanceEvaluator", "Obstacle", "Proximity", "Scene", "SceneError", "SceneWorld",
           "Shape", "State", "add_clearance_constraints", "builtin_scenes", "heightmap_height", "load_scene", "shape_mesh"]
