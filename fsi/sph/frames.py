"""ParaView particle files: one VTK UnstructuredGrid file (.vtu of vertex cells, binary base64,
written by hand; meshio and ParaView read it) per frame with point data velocity, pressure,
density, and a .pvd collection listing them."""
from __future__ import annotations

import base64
import os
import re

import numpy as np

_TYPES = {np.dtype(np.float64): "Float64", np.dtype(np.int64): "Int64", np.dtype(np.uint8): "UInt8"}


def _b64(a: np.ndarray) -> str:
    raw = np.ascontiguousarray(a).tobytes()
    return base64.b64encode(np.array([len(raw)], np.uint64).tobytes() + raw).decode("ascii")


def _array(name, a, ncomp):
    return (f'<DataArray type="{_TYPES[a.dtype]}" Name="{name}" NumberOfComponents="{ncomp}" '
            f'format="binary">{_b64(a)}</DataArray>')


def write_vtu(path: str, x: np.ndarray, fields: dict[str, np.ndarray]) -> None:
    """Points x (n, 2) as vertices; fields: name -> (n,) or (n, 2) arrays (2D vectors are
    written with a zero z component)."""
    n = x.shape[0]
    pts = np.zeros((n, 3)); pts[:, :2] = x
    conn = np.arange(n, dtype=np.int64)
    offs = np.arange(1, n + 1, dtype=np.int64)
    pd = []
    for name, f in fields.items():
        f = np.asarray(f, dtype=np.float64)
        if f.ndim == 2:
            g = np.zeros((n, 3)); g[:, :f.shape[1]] = f
            pd.append(_array(name, g, 3))
        else:
            pd.append(_array(name, f, 1))
    types = np.ones(n, dtype=np.uint8)                     # VTK_VERTEX
    xml = ('<?xml version="1.0"?>\n<VTKFile type="UnstructuredGrid" version="1.0" byte_order="LittleEndian" '
           'header_type="UInt64">\n<UnstructuredGrid>\n'
           f'<Piece NumberOfPoints="{n}" NumberOfCells="{n}">\n'
           f'<PointData Scalars="pressure" Vectors="velocity">\n' + "\n".join(pd) + '\n</PointData>\n'
           f'<Points>\n{_array("Points", pts, 3)}\n</Points>\n'
           f'<Cells>\n{_array("connectivity", conn, 1)}\n{_array("offsets", offs, 1)}\n'
           f'{_array("types", types, 1)}\n</Cells>\n'
           '</Piece>\n</UnstructuredGrid>\n</VTKFile>\n')
    with open(path, "w") as fh:
        fh.write(xml)


def update_pvd(pvd: str, t: float, rel: str) -> None:
    """Add (t, rel) to a .pvd collection, dropping entries at or after t (a resumed run)."""
    entries = []
    if os.path.isfile(pvd):
        with open(pvd) as fh:
            text = fh.read()
        for m in re.finditer(r'<DataSet timestep="([^"]+)"[^>]*file="([^"]+)"', text):
            if float(m.group(1)) < t - 1e-15 and m.group(2) != rel:
                entries.append((float(m.group(1)), m.group(2)))
    entries.append((t, rel))
    body = "\n".join(f'<DataSet timestep="{tt:.9g}" group="" part="0" file="{f}"/>' for tt, f in entries)
    with open(pvd, "w") as fh:
        fh.write('<?xml version="1.0"?>\n<VTKFile type="Collection" version="0.1">\n<Collection>\n'
                 f'{body}\n</Collection>\n</VTKFile>\n')
