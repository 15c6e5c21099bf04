"""The life of a coat, one concept a module, from the bottom up:

- ``owners``: finding coats and what each holds (explicit ID pointers, shared by equal coats), and
  writing a coat's settings in bulk without its callbacks;
- ``params``: a coat's settings as FurGen parameters, and the keys of what was baked from them;
- ``textures``: the texture images, the lookup texture and lights group, the materials and wrapper;
- ``sync``: the modifiers' inputs (coat, shadow proxy, motion), fur shadows and Cycles' bounces;
- ``shot``: the shot scan that fixes a stable shell count;
- ``build``: rebuilding whatever a coat's settings need, in steps;
- ``life``: making, re-dressing (presets) and removing coats;
- ``baking``: a coat turned into a plain mesh, a glTF file, or a motion bake.

What a property change redoes is decided one floor up, in ``addon/changes.py``.
"""
