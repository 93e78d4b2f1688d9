"""Calibration rigs as data (``scenes/data/*.json``) and their loader.

>>> from scenes import list_scenes, load_scene
>>> list_scenes()
['cloud', 'corner', 'plane', 'two-faces']
>>> load_scene("two-faces").points_world_mm.shape
(512, 3)
"""

from .loader import Rig, list_scenes, load_scene, DEFAULT_SCENE

__all__ = ["Rig", "list_scenes", "load_scene", "DEFAULT_SCENE"]
