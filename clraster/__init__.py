"""clraster: an OpenCL tiled rasterizer with flat, Gouraud and Phong shading."""

from . import meshes, stability
from .context import Context, list_devices
from .geometry import VertexNormals, vertex_normals
from .mapping import Mapping
from .meshes import MeshData, load_mesh
from .raster import Fragments, rasterize
from .render import Frame, render
from .scene import Camera, Light, Material, Mesh, Scene, load_scene
from .textures import Texture, sample
from .variant import VariantKey

__all__ = [
    "Camera", "Context", "Fragments", "Frame", "Light", "Mapping", "Material", "Mesh",
    "MeshData", "Scene", "Texture", "VariantKey", "VertexNormals", "list_devices", "load_mesh",
    "load_scene", "meshes", "rasterize", "render", "sample", "stability", "vertex_normals",
]
