"""The XDMF 3 text of the field output: ``fields.xdmf`` and each ``fields.<block>.xdmf``.

One temporal collection per block, one <Grid> per completed frame pointing into the HDF5
segments (the layout and why tensors are written as 9-component ``Tensor`` are in
:mod:`arlequin.results.fields`). Pure text: the writer keeps each frame's encoded <Grid> and
rewrites the documents from them, so a frame costs no re-formatting of earlier ones.
"""

from __future__ import annotations

from xml.sax.saxutils import quoteattr

from arlequin.results.field_blocks import _ATTRIBUTE_TYPE, _CELL_NODES, H5_NAME, Block, frame_key

#: The text around the collections of an XDMF document.
XDMF_HEAD = b'<?xml version="1.0" encoding="utf-8"?>\n<Xdmf Version="3.0">\n  <Domain>\n'
XDMF_TAIL = b"  </Domain>\n</Xdmf>\n"


def mesh_xml(b: Block) -> str:
    """The <Topology> and <Geometry> of block ``b`` (the reference mesh, in ``fields.h5``)."""
    n = b.n_points
    if b.kind != "points":
        topology = {"hexahedron": "Hexahedron", "tetra": "Tetrahedron", "triangle": "Triangle"}[b.kind]
        topo = (
            f'        <Topology TopologyType="{topology}" NumberOfElements="{b.n_cells}">\n'
            f'          <DataItem Dimensions="{b.n_cells} {_CELL_NODES[b.kind]}" '
            f'DataType="Int" Precision="4" '
            f'Format="HDF">{H5_NAME}:/mesh/{b.name}/connectivity</DataItem>\n'
            f"        </Topology>\n"
        )
    else:
        topo = (
            f'        <Topology TopologyType="Polyvertex" NumberOfElements="{n}" '
            f'NodesPerElement="1">\n'
            f'          <DataItem Dimensions="{n} 1" DataType="Int" Precision="4" '
            f'Format="HDF">{H5_NAME}:/mesh/{b.name}/connectivity</DataItem>\n'
            f"        </Topology>\n"
        )
    geom = (
        f'        <Geometry GeometryType="XYZ">\n'
        f'          <DataItem Dimensions="{n} 3" DataType="Float" Precision="8" '
        f'Format="HDF">{H5_NAME}:/mesh/{b.name}/points</DataItem>\n'
        f"        </Geometry>\n"
    )
    return topo + geom


def frame_xml(b: Block, k: int, time: float, h5name: str, mesh: str, prec: int) -> str:
    """The <Grid> of frame ``k`` of block ``b`` at ``time`` (s): the ``mesh`` text of
    :func:`mesh_xml` and one <Attribute> per variable, stored in ``h5name`` with ``prec`` bytes
    a value."""
    parts = [
        f'      <Grid Name={quoteattr(b.name)} GridType="Uniform">\n',
        f'        <Time Value="{float(time)!r}"/>\n',
        mesh,
    ]
    for var, center in ((v, spec[0]) for v, spec in b.variables.items()):
        shape = b.stored_shape(var)
        dims = " ".join(str(s) for s in shape)
        kind = _ATTRIBUTE_TYPE[1 if len(shape) == 1 else shape[1]]
        parts.append(
            f'        <Attribute Name={quoteattr(var)} AttributeType="{kind}" '
            f'Center="{"Node" if center == "node" else "Cell"}">\n'
            f'          <DataItem Dimensions="{dims}" DataType="Float" Precision="{prec}" '
            f'Format="HDF">{h5name}:/frames/{b.name}/{var}/{frame_key(k)}</DataItem>\n'
            f"        </Attribute>\n"
        )
    parts.append("      </Grid>\n")
    return "".join(parts)


def collection_xml(b: Block, frames: bytes, new: bytes | None) -> list[bytes]:
    """One block's temporal collection: the completed ``frames`` (their <Grid>s) plus ``new``."""
    out = [
        f'    <Grid Name={quoteattr(b.name)} GridType="Collection" '
        f'CollectionType="Temporal">\n'.encode(),
        frames,
    ]
    if new is not None:
        out.append(new)
    out.append(b"    </Grid>\n")
    return out
