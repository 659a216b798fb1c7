"""Material registry: the deck's ``model:`` name -> a builder returning a :class:`Material`.

Adding a material is one module with a ``build(spec) -> Material`` and one line here.
"""

from arlequin.materials import elastic, mazars, neo_hookean
from arlequin.materials.base import Material

REGISTRY = {
    "elastic": elastic.build,
    "neo_hookean": neo_hookean.build,
    "mazars": mazars.build,
}


def build_material(spec) -> Material:
    """Instantiate the material described by a validated deck material spec."""
    return REGISTRY[spec.model](spec)


__all__ = ["REGISTRY", "Material", "build_material"]
