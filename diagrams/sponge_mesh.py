"""Tetrahedral meshes of the sponge: pure numpy (generation, checks, the top outline)
and the VTK legacy files Drake's deformable bodies read.

``box_tetrahedra`` splits each cell of a structured grid into six tetrahedra around
its main diagonal (Kuhn's subdivision: conforming across cells), every one oriented
to a positive volume (Drake refuses inverted tetrahedra). ``top_outline`` finds the
boundary loop of a mesh's top face from its tetrahedra alone, so it serves generated
and loaded meshes alike.
"""

import itertools
from pathlib import Path

import numpy as np


def box_tetrahedra(size, cells) -> tuple[np.ndarray, np.ndarray]:
    """Vertices (N, 3) and tetrahedra (T, 4) of a length x width x thickness box centred
    at the origin, ``cells`` = (nx, ny, nz) cells per side."""
    size, cells = np.asarray(size, dtype=float), [int(n) for n in cells]
    if size.shape != (3,) or not np.all(size > 0) or len(cells) != 3 or min(cells) < 1:
        raise ValueError(f"a box mesh needs 3 positive sizes and 3 cell counts >= 1, got "
                         f"{size.tolist()} and {cells}")
    axes = [np.linspace(-0.5 * s, 0.5 * s, n + 1) for s, n in zip(size, cells, strict=True)]
    grid = np.stack(np.meshgrid(*axes, indexing="ij"), axis=-1)
    vertices = grid.reshape(-1, 3)
    shape = tuple(n + 1 for n in cells)

    def index(i, j, k):
        return np.ravel_multi_index((i, j, k), shape)

    tets = []
    for i, j, k in itertools.product(*(range(n) for n in cells)):
        for order in itertools.permutations(range(3)):
            corner, path = [0, 0, 0], [index(i, j, k)]
            for axis in order:  # walk the cell's edges from corner 000 to corner 111
                corner[axis] = 1
                path.append(index(i + corner[0], j + corner[1], k + corner[2]))
            tets.append(path)
    return vertices, orient_positively(vertices, np.array(tets))


def tetrahedron_volumes(vertices: np.ndarray, tets: np.ndarray) -> np.ndarray:
    a, b, c, d = (vertices[tets[:, m]] for m in range(4))
    return np.einsum("ij,ij->i", np.cross(b - a, c - a), d - a) / 6.0


def orient_positively(vertices: np.ndarray, tets: np.ndarray) -> np.ndarray:
    """The tetrahedra with two vertices swapped where the volume was negative."""
    tets = tets.copy()
    flip = tetrahedron_volumes(vertices, tets) < 0
    tets[flip] = tets[flip][:, [0, 2, 1, 3]]
    return tets


def check_mesh(vertices: np.ndarray, tets: np.ndarray, source: str = "mesh") -> None:
    """Raise a one-line ValueError unless every tetrahedron has a positive volume."""
    if vertices.ndim != 2 or vertices.shape[1] != 3 or tets.ndim != 2 or tets.shape[1] != 4 \
            or len(tets) == 0:
        raise ValueError(f"{source}: a tetrahedral mesh needs (N, 3) vertices and (T, 4) "
                         "tetrahedra")
    if tets.min() < 0 or tets.max() >= len(vertices):
        raise ValueError(f"{source}: tetrahedra refer to vertices that do not exist")
    if not np.all(np.isfinite(vertices)):
        raise ValueError(f"{source}: vertex coordinates must be finite")
    volumes = tetrahedron_volumes(vertices, tets)
    if np.any(volumes <= 1e-15):
        raise ValueError(f"{source}: {int(np.sum(volumes <= 1e-15))} of {len(tets)} "
                         "tetrahedra are inverted or flat (non-positive volume)")


def write_vtk(path: Path, vertices: np.ndarray, tets: np.ndarray) -> None:
    """An ASCII VTK legacy unstructured grid of tetrahedra (cell type 10)."""
    lines = ["# vtk DataFile Version 3.0", "sponge", "ASCII", "DATASET UNSTRUCTURED_GRID",
             f"POINTS {len(vertices)} double"]
    lines += [" ".join(f"{x:.12g}" for x in p) for p in vertices]
    lines.append(f"CELLS {len(tets)} {5 * len(tets)}")
    lines += [f"4 {a} {b} {c} {d}" for a, b, c, d in tets]
    lines.append(f"CELL_TYPES {len(tets)}")
    lines += ["10"] * len(tets)
    Path(path).write_text("\n".join(lines) + "\n")


def read_vtk(path: Path) -> tuple[np.ndarray, np.ndarray]:
    """Vertices and tetrahedra of an ASCII VTK legacy unstructured grid; a one-line
    ValueError for anything else."""
    try:
        tokens = Path(path).read_text().split()
    except (OSError, UnicodeDecodeError) as error:
        raise ValueError(f"mesh file {path}: {' '.join(str(error).split())}") from None
    try:
        at = tokens.index("POINTS")
        n = int(tokens[at + 1])
        vertices = np.array(tokens[at + 3:at + 3 + 3 * n], dtype=float).reshape(n, 3)
        at = tokens.index("CELLS")
        cells = int(tokens[at + 1])
        data = np.array(tokens[at + 3:at + 3 + 5 * cells], dtype=int).reshape(cells, 5)
        at = tokens.index("CELL_TYPES")
        types = np.array(tokens[at + 2:at + 2 + cells], dtype=int)
    except (ValueError, IndexError):
        raise ValueError(f"mesh file {path} is not an ASCII VTK unstructured grid of "
                         "tetrahedra") from None
    if np.any(data[:, 0] != 4) or np.any(types != 10):
        raise ValueError(f"mesh file {path}: every cell must be a tetrahedron (VTK type 10)")
    return vertices, data[:, 1:]


def boundary_faces(tets: np.ndarray) -> np.ndarray:
    """The triangles (F, 3) that belong to exactly one tetrahedron."""
    faces = np.concatenate([tets[:, [1, 2, 3]], tets[:, [0, 2, 3]], tets[:, [0, 1, 3]],
                            tets[:, [0, 1, 2]]])
    keys, counts = np.unique(np.sort(faces, axis=1), axis=0, return_counts=True)
    return keys[counts == 1]


def top_outline(vertices: np.ndarray, tets: np.ndarray, tolerance: float = 1e-6) -> np.ndarray:
    """Vertex indices of the boundary loop of the mesh's top face (the boundary
    triangles at the largest z), counter-clockwise seen from above."""
    top = vertices[:, 2].max() - tolerance
    faces = boundary_faces(tets)
    faces = faces[np.all(vertices[faces, 2] >= top, axis=1)]
    if len(faces) == 0:
        raise ValueError("the mesh has no flat top face to take the contour from")
    edges = np.sort(np.concatenate([faces[:, [0, 1]], faces[:, [1, 2]], faces[:, [0, 2]]]),
                    axis=1)
    keys, counts = np.unique(edges, axis=0, return_counts=True)
    rim = keys[counts == 1]
    neighbours: dict[int, list[int]] = {}
    for a, b in rim:
        neighbours.setdefault(int(a), []).append(int(b))
        neighbours.setdefault(int(b), []).append(int(a))
    if any(len(n) != 2 for n in neighbours.values()):
        raise ValueError("the mesh's top face is not bounded by one simple loop")
    loop, previous = [int(rim[0, 0])], None
    while True:
        current = loop[-1]
        following = [n for n in neighbours[current] if n != previous][0]
        if following == loop[0]:
            break
        loop.append(following)
        previous = current
    if len(loop) != len(neighbours):
        raise ValueError("the mesh's top face is bounded by more than one loop")
    xy = vertices[loop, :2]
    area = 0.5 * np.sum(xy[:, 0] * np.roll(xy[:, 1], -1) - np.roll(xy[:, 0], -1) * xy[:, 1])
    return np.array(loop if area > 0 else loop[::-1])
