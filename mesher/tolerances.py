"""All tolerances of pentamesh in one place, with their units in their names."""

#: Vertices closer than this are welded into one on load (mm).
WELD_TOLERANCE_MM = 1e-6

#: Triangles with a smaller area are degenerate and dropped on load (mm^2).
DEGENERATE_AREA_MM2 = 1e-12

#: Rays within this distance of a triangle edge count as hitting it (mm, in xy).
RAY_EDGE_TOLERANCE_MM = 1e-9

#: Two hits of one ray closer than this along z are the same hit (mm), as when
#: a ray passes exactly through an edge shared by two triangles.
HIT_MERGE_MM = 1e-7

#: Along one ray, leaving a surface and entering it again within this distance
#: is a seam inside one wall (two shells glued together), not a gap (mm).
SHELL_SEAM_MM = 0.2

#: Default minimum gap between the two surfaces for a column to be meshed (mm).
MIN_THICKNESS_MM = 0.1

#: No smoothing step may make a wedge edge along z shorter than this (mm).
MIN_EDGE_HEIGHT_MM = 1e-3

#: Default steepest surface slope (|dz/dxy|, 50 is 88.9 degrees) a meshed base
#: triangle may have: steeper is a cliff (a silhouette seen along z), not a wall.
MAX_SLOPE = 50.0

#: Skin steeper than this (|dz/dxy|, 4 is 76 degrees) is seen edge-on along z:
#: a virtual surface that folds or crosses the skin there is a warning (those
#: columns come out as contact or folds), not an error.
STEEP_SKIN_SLOPE = 4.0

#: A surface whose bounding-box diagonal is outside this range is probably not
#: in millimetres (a face is about 200 mm across).
PLAUSIBLE_SIZE_MM = (30.0, 5000.0)

#: A landmark read from a file may lie at most this far from the surface it is
#: snapped onto (mm); farther means the file belongs to another surface or is
#: in other units.
LANDMARK_SNAP_MM = 2.0

#: Landmarks whose xy spread across their main line is below this fraction of
#: the spread along it are (nearly) on one line: no surface can be defined.
COLLINEAR_RATIO = 0.02

#: Below this fraction of the face's projected area covered by the convex hull
#: of the landmarks (in xy), the depths are mostly extrapolated: warn.
MIN_COVERAGE = 0.25

#: Rays start this far from the bone vertex so a zero-depth vertex does not
#: hit its own skin vertex (mm).
RAY_START_MM = 1e-6

# --------------------------------------------------------------------------- repair (mesher.repair)

#: Faces more skewed than this (OpenFOAM's measure) are repaired: checkMesh's
#: limit (4) with a margin, since solvers' own checks differ slightly in rounding.
REPAIR_MAX_FOAM_SKEWNESS = 3.5

#: Rebuilds of the repair loop, at most.
REPAIR_MAX_ROUNDS = 6

#: Wedges whose bottom and top slope at most this (|dz| over the horizontal
#: length of each base edge, 2 is 63 degrees) ...
REGULAR_MAX_SLOPE = 2.0
#: ... and whose side edges are at least this ...
REGULAR_MIN_HEIGHT_CELLS = 0.02
#: ... and at most this many times their longest base edge are regular: no
#: check can reject them, so the repair does not judge them (mesher.repair).
REGULAR_MAX_HEIGHT_CELLS = 3.0

# --------------------------------------------------------------------------- CFD stack (mesher.stack)

#: Steepest respirator interface along a base edge of the CFD stack (|dz/dxy|, about 79 degrees):
#: steeper cup sides are lowered to it (mesher.slope_limit). At 4 (76 degrees) and 5 the refined
#: NIOSH mask case keeps its deadspace; at 8 a ring of sliver cells still cut it off at 0.47 mm cells.
MAX_WALL_SLOPE = 5.0
#: ... by at most this many local cell sizes and this many mm along z (on a wall of slope 5, 2.5 mm
#: along z is 0.5 mm across it). 4 cells keep the deadspace at 0.58 mm cells, 2 do not.
WALL_SLOPE_MAX_LOWER_CELLS = 4.0
WALL_SLOPE_MAX_LOWER_MM = 2.5
#: Fluent limits the CFD repair holds every cell to, better than the paper's
#: mesh (skewness 0.945, aspect ratio 342, squish 0.975).
CFD_MAX_SKEWNESS = 0.94
CFD_MAX_ASPECT_RATIO = 300.0
CFD_MAX_SQUISH = 0.95

#: Thinner air gaps between a respirator wall and the skin (or another wall)
#: are contact (mm).
MIN_AIR_GAP_MM = 0.5
#: Thinner respirator walls are widened to this (mm).
MIN_WALL_MM = 0.3
#: No layer of a virtual slot of the stack is thinner than this (mm).
MIN_LAYER_MM = 0.1

#: Deepest soft-tissue depth a landmark may have (mm). The deepest published
#: adult facial means (buccal and gonial sites, T-Table and Rhine) are about
#: 20 to 30 mm with SDs of 5 to 7 mm; a depth past this is a slip (500 typed
#: for 5.00) and would mesh a block of air as tissue.
MAX_TISSUE_DEPTH_MM = 60.0

#: A depth more than this many of the table's standard deviations above its
#: mean is accepted with a warning (typed on purpose, or a slip to check).
TABLE_WARN_SD = 3.0
