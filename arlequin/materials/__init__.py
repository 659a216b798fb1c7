"""Material registry: the deck's ``model:`` name -> its module.

Each module defines ``Spec``, its deck keys (a :class:`arlequin.deck.types.MaterialSpec`
subclass with ``model: Literal["<name>"]``), and ``build(spec) -> Material``. The deck schema
builds the discriminated union of the materials from this mapping
(:func:`arlequin.deck.schema.material_spec`), so adding a material is one module and one line
here.
"""

from arlequin.materials import elastic, hjc, j2, mazars, neo_hookean, rigid
from arlequin.materials.base import Material

MATERIALS = {
    "elastic": elastic,
    "neo_hookean": neo_hookean,
    "mazars": mazars,
    "hjc": hjc,
    "j2": j2,
    "rigid": rigid,
}


def build_material(spec) -> Material:
    """Instantiate the material described by a validated deck material spec (``spec.model``
    names its module; any object with the module's attributes does)."""
    return MATERIALS[spec.model].build(spec)


__all__ = ["MATERIALS", "Material", "build_material"]
