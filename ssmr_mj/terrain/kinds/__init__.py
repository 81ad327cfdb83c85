"""One module per terrain kind.

Each holds a ``TerrainKind`` subclass that registers itself; ``ssmr_mj.terrain.kind.load_kinds``
imports every module here, so adding a kind is adding a module.
"""
