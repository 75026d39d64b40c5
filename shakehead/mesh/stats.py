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
        bounds ([min xyz], [max xyz], file units), extent, watertight, boundary_edges
        (used by one face), non_manifold_edges (by more than two), degenerate_faces
        (zero area or a repeated vertex).
    """
    import trimesh

    vs = [np.asarray(g.vertices, dtype=np.float64) for g in geoms]
    offsets = np.cumsum([0] + [len(v) for v in vs[:-1]])
    v = np.concatenate(vs)
    f = np.concatenate([np.asarray(g.faces, dtype=np.int64) + o for g, o in zip(geoms, offsets, strict=True)])
    welded = trimesh.Trimesh(vertices=v, faces=f, process=False)
    welded.merge_vertices(merge_tex=True, merge_norm=True)
    wf = np.asarray(welded.faces)
    edges = np.sort(np.concatenate([wf[:, [0, 1]], wf[:, [1, 2]], wf[:, [2, 0]]]), axis=1)
    _, counts = np.unique(edges, axis=0, return_counts=True)
    wv = np.asarray(welded.vertices)
    repeated = (wf[:, 0] == wf[:, 1]) | (wf[:, 1] == wf[:, 2]) | (wf[:, 2] == wf[:, 0])
    area2 = np.linalg.norm(np.cross(wv[wf[:, 1]] - wv[wf[:, 0]], wv[wf[:, 2]] - wv[wf[:, 0]]), axis=1)
    used = v[np.unique(f)]
    lo, hi = used.min(axis=0), used.max(axis=0)
    tiny = (np.linalg.norm(hi - lo) ** 2) * 1e-14
    return {
        "vertices": int(len(v)), "faces": int(len(f)), "welded_vertices": int(len(wv)),
        "geometries": len(geoms), "materials": int(materials), "textures": int(textures),
        "bounds": [lo.tolist(), hi.tolist()], "extent": (hi - lo).tolist(),
        "watertight": bool(len(counts) and np.all(counts == 2)),
        "boundary_edges": int(np.sum(counts == 1)), "non_manifold_edges": int(np.sum(counts > 2)),
        "degenerate_faces": int(np.sum(repeated | (area2 <= tiny))),
    }
