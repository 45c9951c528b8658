"""Simulated tactile frames: object height maps rendered with Taxim.

objects      parameterised height maps of the paper's objects and the registry
grid         the sensor pixel grid in mm (sensor frame, y up)
renderer     TaximRenderer: RGB frames + ground-truth normals (taxim/jax, lazily)
dataset      canonical / random-yaw sets, cached on disk
tactile_set  TactileSet container and its .npz format
gallery      python -m equitac_sdk.sim.gallery --out docs/img/objects.png

Importing this package imports neither taxim nor jax (nor torch).
"""
from equitac_sdk.sim.dataset import (
    DEFAULT_MAX_OFFSET_MM,
    DEFAULT_NOISE_STD,
    canonical_set,
    default_renderer,
    random_yaw_set,
    render_object_set,
)
from equitac_sdk.sim.grid import SensorGrid
from equitac_sdk.sim.objects import (
    DEMO_OBJECT,
    OBJECTS,
    TABLE_I_OBJECTS,
    TABLE_II_OBJECTS,
    BrushSpec,
    CoinSpec,
    KeySpec,
    ObjectSpec,
    ScrewSpec,
    get_object,
    sample_height_map,
)
from equitac_sdk.sim.renderer import TaximRenderer
from equitac_sdk.sim.tactile_set import TactileSet

__all__ = [
    "DEFAULT_MAX_OFFSET_MM", "DEFAULT_NOISE_STD", "DEMO_OBJECT", "OBJECTS", "TABLE_I_OBJECTS",
    "TABLE_II_OBJECTS", "BrushSpec", "CoinSpec", "KeySpec", "ObjectSpec", "ScrewSpec", "SensorGrid",
    "TactileSet", "TaximRenderer", "canonical_set", "default_renderer", "get_object", "random_yaw_set",
    "render_object_set", "sample_height_map",
]
