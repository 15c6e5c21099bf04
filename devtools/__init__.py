"""What the tests and the benchmarks share, and the extension never ships: Pelt installed from its zip
into a throw-away user folder (``blender``), scenes and renders (``scenes``), image measurements
(``metrics``) and a binary glTF reader (``glb``).

Import ``devtools.blender`` before ``bpy`` where a process must not touch the user's own Blender
configuration (it sets ``BLENDER_USER_RESOURCES`` to a scratch folder when nothing set it first)."""
