# A snapshot of one agent's probability maps (latched: transient local).
#
# Grid geometry follows nav_msgs/MapMetaData: `width` columns along x and `height`
# rows along y, cell (row, col) has its lower-left corner at
# (origin.x + col * resolution, origin.y + row * resolution) in frame_id.
# Each layer is row-major: value of cell (row, col) = data[layer_offset + row * width + col].

std_msgs/Header header          # stamp: simulated time of `step`; frame_id: "map"
uint32 agent_id                 # owner of the maps
uint32 step                     # decision step of the snapshot
uint64 version                  # increases by one with every applied reading
float32 resolution              # [m/cell]
uint32 width                    # number of columns
uint32 height                   # number of rows
geometry_msgs/Pose origin       # pose of cell (0, 0)'s corner in frame_id
string[] layer_names            # one per layer: "target_1", ..., "virtual", "uncertainty"
float32[] data                  # len(layer_names) * width * height values: probabilities in [0, 1] (uncertainty layer: in [0, 1])
float64[] data64                # the same values in double precision when the mission sets record.belief_precision: double (data is then empty)
