"""L5: meshes of the Gaussian map (paper §III-D): flat Gaussians, SDF and floor-normal terms, Poisson;
and the TSDF baseline of rendered depth."""

from mgslam.mesh.build import MESH_FILE, MeshResult, build_meshes, mesh_file_name

__all__ = ["MESH_FILE", "MeshResult", "build_meshes", "mesh_file_name"]
