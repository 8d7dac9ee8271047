"""Device-free input: the scene model, scene files, meshes, normals, textures, mappings.

Nothing here touches OpenCL; frame/ turns a Scene into kernel inputs.
"""

from .mapping import Mapping, map_points
from .meshes import MeshData, load_mesh
from .model import Camera, Light, Material, Mesh, Scene
from .normals import VertexNormals, find_t_junctions, split_t_junctions, vertex_normals
from .textures import Texture
from .toml import load_scene

__all__ = [
    "Camera", "Light", "Mapping", "Material", "Mesh", "MeshData", "Scene", "Texture",
    "VertexNormals", "find_t_junctions", "load_mesh", "load_scene", "map_points",
    "split_t_junctions", "vertex_normals",
]
