"""Mesh statistics for the review page: counts, bounds in file units, and the mesh's health (trimesh; no Mitsuba).

Counted on every geometry together, node transforms applied, after welding
by position alone (``merge_vertices(merge_tex=True, merge_norm=True)``): a
UV seam or a hard edge splits vertices in the file but is no hole.
"""

from __future__ import annotations

import numpy as np


def mesh_stats(geoms, materials: int = 0, textures: int = 0) -> dict:
    """Statistics of a file's triangle geometries (trimesh.Trimesh, in file units).

    Returns
    -------
    dict
        vertices, faces (as stored), welded_vertices, geometries, materials, textures,
        bounds ([min xyz], [max xyz], file units), extent, area (file units squared), watertight, boundary_edges
        (used by one face), non_manifold_edges (by more than two), degenerate_faces
        (zero area or a repeated vertex).
    """
    import trimesh

    # plain geometry only: concatenating the visuals would merge texture atlases for nothing
    joined = trimesh.util.concatenate([trimesh.Trimesh(vertices=g.vertices, faces=g.faces, process=False)
                                       for g in geoms])
    welded = joined.copy()
    welded.merge_vertices(merge_tex=True, merge_norm=True)
    edge_use = np.bincount(welded.edges_unique_inverse, minlength=len(welded.edges_unique))
    lo, hi = joined.bounds  # of the vertices that faces use
    tiny = float(np.linalg.norm(hi - lo)) ** 2 * 1e-14  # zero area, relative to the mesh's size
    return {
        "vertices": len(joined.vertices), "faces": len(joined.faces), "welded_vertices": len(welded.vertices),
        "geometries": len(geoms), "materials": int(materials), "textures": int(textures),
        "bounds": [lo.tolist(), hi.tolist()], "extent": joined.extents.tolist(), "area": float(joined.area),
        "watertight": bool(welded.is_watertight),
        "boundary_edges": int(np.sum(edge_use == 1)), "non_manifold_edges": int(np.sum(edge_use > 2)),
        "degenerate_faces": int(np.sum(2 * welded.area_faces <= tiny)),  # a repeated vertex gives zero area too
    }
