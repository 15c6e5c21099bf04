"""Install a built Pelt zip into the bpy module's user folder (BLENDER_USER_RESOURCES), as Blender's
Preferences > Install from Disk does. Used by `make install`.

    BLENDER_USER_RESOURCES=out/blender-user .venv/bin/python scripts/install.py dist/pelt-0.1.0.zip

The bpy module does not keep an extension enabled from one process to the next, so a script using Pelt
there enables it first (see the README)."""

import os
import sys


def main(argv):
    if len(argv) != 1 or not argv[0].endswith(".zip"):
        print("usage: install.py PELT_ZIP", file=sys.stderr)
        return 2
    if not os.environ.get("BLENDER_USER_RESOURCES"):
        print("install.py: set BLENDER_USER_RESOURCES to the user folder to install into", file=sys.stderr)
        return 2
    os.makedirs(os.environ["BLENDER_USER_RESOURCES"], exist_ok=True)
    import bpy
    result = bpy.ops.extensions.package_install_files(filepath=os.path.abspath(argv[0]), repo="user_default",
                                                      enable_on_install=True)
    if result != {"FINISHED"}:
        return 1
    print(f"install.py: Pelt installed into {os.environ['BLENDER_USER_RESOURCES']}")
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
