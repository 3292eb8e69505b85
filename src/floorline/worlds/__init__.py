"""Indoor worlds: the ``world.yaml`` schema, procedural textures, the generator and top views (DESIGN §4.1).

Import the submodules directly (``floorline.worlds.schema``, ``.generator``, ``.textures``); this
package file stays import-light so ``sim/`` and the CLI pay only for what they use.
"""
