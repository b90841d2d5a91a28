"""The built-in scene files (YAML with their height grids), installed as `dgmc_drake.scenes`.

Load one with `dgmc_drake.geometry.load_scene(name)`; `dgmc_drake.geometry.builtin_scenes()` lists them.
"""
