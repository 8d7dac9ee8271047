"""clraster: an OpenCL tiled rasterizer with flat, Gouraud and Phong shading."""

from . import meshes
from .context import Context, list_devices
from .geometry import VertexNormals, vertex_normals
from .meshes import MeshData, load_mesh
from .raster import Fragments, rasterize
from .render import Frame, render
from .scene import Camera, Light, Material, Mesh, Scene, load_scene
from .variant import VariantKey

__all__ = [
    "Camera", "Context", "Fragments", "Frame", "Light", "Material", "Mesh", "MeshData",
    "Scene", "VariantKey", "VertexNormals", "list_devices", "load_mesh", "load_scene",
    "meshes", "rasterize", "render", "vertex_normals",
]
