"""Names of the attributes the geometry writes and the materials read (both sides import this)."""

HEIGHT = "pelt_height"            # point float: 0 at the skin, 1 at the top shell / fin tip; a shell shows slice round(h * slices) - 1
WEIGHT = "pelt_weight"            # point float: slices a shell stands for (0 = faded out); see furgen.shells
FILL = "pelt_fill"                # point float: exponent of the coat's transmittance for the other slices it stands for
KIND = "pelt_kind"                # face int: 1 shell, 2 fin
TANGENT = "pelt_tangent"          # point vector: mean hair direction (object space)
BASE_NORMAL = "pelt_base_normal"  # point vector: the surface normal under this point (object space)
UV = "pelt_uv"                    # corner 2-D vector: texture coordinates in tiles
DENSITY = "pelt_density"          # point float, on the core's skin and fins: density mask value (1 where there is no mask)
BARE = "pelt_bare"                # point float on the coat, with a density mask only: 1 - its value (missing reads 0: full density)
LIFT = "pelt_lift"                # point vector, inside the node tree only: offset of the top shell
REACH = "pelt_reach"              # point float, inside the coat's own group only: the length of pelt_lift (which is along pelt_tangent)
NEED = "pelt_need"                # point float, measure mode only: the shell count the camera wants
VERTEX = "pelt_vertex"            # point int, with motion only: the surface vertex a coat vertex grows from
FIN_WEIGHT = "pelt_fin_weight"    # point float, on fins: the grazing chord's share, sqrt(R) over the skin's mean (mean 1)
COMB = "pelt_comb"                # corner colour on the surface: hair direction in UV space, RG = 0.5 + 0.5 * (du, dv)
COLOR = "pelt_color"              # point colour on the coat: the surface's colour under it (Colour Source), root colour of the fur
SURFACE_COLOR = "pelt_surface_color"  # point colour on the surface: Pelt's reading of the Colour Source image at each skin point
VARIANT = "pelt_variant"          # point vector on the coat: the surface maps' values under it (x: the first map, y: the second)
SURFACE_MAPS = ("pelt_surface_map_1", "pelt_surface_map_2")   # point floats on the surface: Pelt's reading of a Surface Map image
DENSITY_GROUP = "Pelt Density"        # vertex group on the surface: the density mask Paint Density and Fur from Curves make
LENGTH_GROUP = "Pelt Length"          # vertex group on the surface: the length map Paint Length and Fur from Curves make
GROOM_COLOR = "pelt_groom_color"      # point colour on the surface: Fur from Curves' reading of the groom's colour

KIND_SHELL = 1
KIND_FIN = 2
SLICES_PER_IMAGE = 4              # shell slices packed into the R, G, B, A channels of one image
