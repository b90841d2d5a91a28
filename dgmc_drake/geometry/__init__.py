"""Scenes and obstacles (thesis Sec. 2.10.2, 5.3.1): the YAML scene format (`load_scene`), scenes from
Drake shapes, model files and SceneGraphs and back (`scene_from_shapes`, `scene_from_model_file`,
`scene_from_scene_graph`, `add_scene_to_diagram`), a scene in Drake's `SceneGraph` with signed distances
to the vehicle (`SceneWorld`), and clearance constraints for DMOC programs (`add_clearance_constraints`)."""

from dgmc_drake.geometry.constraints import (
    ClearanceConstraints,
    ClearanceEvaluator,
    SegmentClearanceEvaluator,
    StepSegmentClearanceEvaluator,
    add_clearance_constraints,
    segment_configurations,
)
from dgmc_drake.geometry.drake_scene import (
    ObstaclePoses,
    SceneRegistration,
    add_scene_to_diagram,
    scene_from_model_file,
    scene_from_scene_graph,
    scene_from_shapes,
    shape_from_drake,
)
from dgmc_drake.geometry.meshes import heightmap_height, shape_mesh
from dgmc_drake.geometry.scene import Beacon, Obstacle, Scene, SceneError, Shape, State, builtin_scenes, load_scene
from dgmc_drake.geometry.world import Proximity, SceneWorld, segment_twists

__all__ = [
    "Beacon",
    "ClearanceConstraints",
    "ClearanceEvaluator",
    "Obstacle",
    "ObstaclePoses",
    "Proximity",
    "Scene",
    "SceneError",
    "SceneRegistration",
    "SceneWorld",
    "SegmentClearanceEvaluator",
    "Shape",
    "State",
    "StepSegmentClearanceEvaluator",
    "add_clearance_constraints",
    "add_scene_to_diagram",
    "builtin_scenes",
    "heightmap_height",
    "load_scene",
    "scene_from_model_file",
    "scene_from_scene_graph",
    "scene_from_shapes",
    "segment_configurations",
    "segment_twists",
    "shape_from_drake",
    "shape_mesh",
]
