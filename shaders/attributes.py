"""Names of the attributes the geometry writes and the materials read (both sides import this)."""

HEIGHT = "pelt_height"            # point float: 0 at the skin, 1 at the top shell / fin tip
KIND = "pelt_kind"                # face int: 1 shell, 2 fin
TANGENT = "pelt_tangent"          # point vector: hair growth direction (object space)
BASE_NORMAL = "pelt_base_normal"  # point vector: the surface normal under this point (object space)
UV = "pelt_uv"                    # corner 2-D vector: texture coordinates in tiles
DENSITY = "pelt_density"          # point float: density mask value (1 where there is no mask)
SHELL = "pelt_shell"              # point int: shell index 0 … S-1 (shells only)
SHELL_COUNT = "pelt_shell_count"  # point float: shells drawn this frame (shells only)

KIND_SHELL = 1
KIND_FIN = 2
SLICES_PER_IMAGE = 4              # shell slices packed into the R, G, B, A channels of one image
