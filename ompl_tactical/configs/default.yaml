# ompl_tactical default configuration: every field, with its default value.
# Units are in the field names. Load with `--config configs/default.yaml`.
vehicle:
  length_m: 3.0
  width_m: 2.0              # the voxel map's cells are half this wide unless terrain.cell_size_m is set
  height_m: 1.8             # obstacles higher than this above seen ground (canopies) do not block
  max_slope_deg: 30.0
  ground_clearance_m: 0.25  # obstacles lower than this do not block
  min_turn_radius_m: 4.0    # the tightest turn (centre line); the kinematic planners keep it
  max_steering_deg: null    # null: atan(attitude.wheelbase_m / min_turn_radius_m); if set, must allow the radius

segmentation:
  mode: whole-map           # whole-map | per-scan | single-plane | csf | patchwork++ | smrf
  distance_threshold_m: 0.3 # epsilon of Algorithm 1
  cone_angle_deg: 40.0      # epsilon_phi of Algorithm 1: steepest admissible ground plane
  iterations: 64            # plane hypotheses per tile (whole-map) or per scan
  tile_size_m: 8.0          # whole-map: RANSAC tile side (at least; sparse surveys get ~48 returns a tile)
  min_tile_points: 12
  below_penalty: 4.0        # lowest-surface prior: score lost per point below a hypothesis
  cell_m: 1.0               # lowest-surface grid
  max_window_m: 18.0        # half-width of the largest window of the progressive opening
  opening_slope: 0.15       # an opening of half-width r lowering a cell by more than this x r: object
  slope_gain: 0.3           # second pass: opening_slope + this x the first pass's ground slope
  max_step_m: 1.5           # neighbouring surface cells further apart than this are broken (walls)
  max_building_m: 120.0     # raised plateaus (roofs) up to this side are rejected; larger ones are terraces
  low_outlier_m: 1.0        # isolated returns this far below all around them are outliers (0: off)
  bridges: object           # object (the benchmarks' rule) | ground (decks a vehicle can drive onto)
  provisional_threshold_m: 0.5   # first band around the surface, before it is refit
  provisional_slope_scalar: 1.25 # ... widened by this x the surface's slope
  threshold_m: 0.3          # final terrain band around the ground surface
  threshold_slope_scalar: 0.5    # ... widened by this x the surface's slope
  foot_cell_m: 0.5          # columns holding points 0.3..foot_height_m above ground are obstacle feet
  foot_height_m: 1.2
  foot_min_points: 2
  face_grade: 1.4           # returns between terrain above and below, where it rises >= this (rise/run), are terrain (0: off)
  crest_grade: 1.0          # returns level with the terrain beside them, >= 2 m above terrain that falls no steeper than this, are terrain (0: off)
  csf:                      # mode csf (extra `csf`: cloth-simulation-filter)
    cloth_resolution_m: 1.0
    rigidness: 3            # 1 steep .. 3 flat terrain
    class_threshold_m: 0.5
    time_step: 0.65
    iterations: 500
    slope_smooth: false
  smrf:                     # mode smrf (extra `smrf`: pysmrf); PDAL filters.smrf's defaults
    cell_m: 1.0
    window_m: 18.0
    slope: 0.15
    threshold_m: 0.5
    scalar: 1.25
  patchwork:                # mode patchwork++ (extra `patchwork`: pypatchworkpp), per scan in J
    sensor_height_m: 1.9
    min_range_m: 0.5
    max_range_m: 100.0

terrain:
  cell_size_m: null         # null: vehicle.width_m / 2
  obstacle_distance_cap_m: 50.0
  obstacle_voxel_m: 0.25    # obstacle points are thinned on this grid before the KD-tree
  unseen: auto              # cells without returns: traversable (paper) | airborne | auto (airborne for LAS/LAZ)
  gap_fill_m: 2.0           # airborne: a no-return cell this close to a terrain return is a sampling gap
  min_return_share: 0.15    # airborne: where fewer cells around returned anything (water), all are blocked

world:
  seed: 0
  size_m: 500.0
  start_xy_m: [60.0, 150.0]
  goal_offset_m: [376.0, 184.0]   # Section V: the goal disk's centre relative to r0
  goal_radius_m: 5.0
  drive_line_spacing_m: 55.0
  scan_spacing_m: 20.0
  lidar:
    channels: 16
    vertical_fov_deg: [-15.0, 15.0]
    horizontal_resolution_deg: 0.5
    max_range_m: 100.0
    min_range_m: 0.5
    range_noise_m: 0.02
    mount_height_m: 1.9
  camera:
    width_px: 80
    height_px: 50
    horizontal_fov_deg: 87.0
    vertical_fov_deg: 58.0
    max_range_m: 8.0
    min_range_m: 0.3
    noise_coefficient_per_m: 0.0015
    mount_height_m: 1.2
    pitch_down_deg: 12.0

planner:                    # tactical A* (Section II-C); mission files set mu1..mu3
  mu1: 2.0
  mu2: 0.0
  mu3: 2.0
  goal_radius_m: 5.0
  snap_radius_m: 5.0        # a start on a roof/in a tree snaps to the nearest valid node this close; a blocked goal disk is recentred likewise
  footprint_margin_m: 0.0   # extra clearance beyond half the vehicle width
  waypoint_tolerance_m: 0.3 # the spline's waypoints: a subsequence of the path within this of it
  max_waypoint_spacing_m: 8.0
  kinematics: dubins        # none (the paper's graph A*) | dubins | reeds-shepp (forward arcs of the turning radius)
  turn_radius_margin: 0.15  # kinematic plans turn at min_turn_radius_m x (1 + this); the spline through them keeps the radius
  primitive_length_m: 2.0   # kinematic A*: length of each arc
  mu4: 0.0                  # weight of the visibility prior (the covert term; 0 = the paper's cost)

speed:                      # eq. (17), used by the trajectory stage
  eta_per_s: 0.5
  v_min_mps: 1.0
  v_max_mps: 5.0
  timing: toppra            # toppra (continuous speed within the acceleration limits) | paper (constant per segment)
  a_long_max_mps2: 1.5
  a_lat_max_mps2: 2.0

attitude:
  frame: rmf                # rmf | frenet | terrain
  wheelbase_m: 2.0
  sample_dt_s: 0.05

exposure:                   # observers at random open spots of the true world (built-in world only), and the prior's threat model
  observers: 50
  range_m: 100.0
  eye_height_m: 1.7
  target_height_m: 1.0      # the vehicle's height seen from the observers
  sample_step_m: 1.0
  min_clearance_m: 3.0
  seed: 0                   # the evaluation's observers
  threat: uniform           # uniform | vantage (spots drawn with p ~ viewshed^2: observation posts)
  candidates: 400           # vantage: open spots the observers are drawn among
  prior_candidates: 800     # the planner's visibility prior (mu4 > 0): hypothetical observer spots
  prior_seed: 1             # ... drawn with this seed, never the evaluation's
  prior_cell_m: 2.0         # ... their viewsheds swept on cells this size (blocks of the map's)

guidance:                   # the online loop (ompl-tactical simulate)
  cycle_s: 2.0              # simulated seconds driven per cycle
  max_cycles: 400
  segmentation: single-plane # per scan, in the sensor frame J: single-plane (Algorithm 1) | whole-map (tiled)
  scan_range_m: 40.0        # points of a scan farther than this from the sensor are not used
  obstacle_floor_m: 0.3     # obstacle points must rise this far above the fused ground to occupy a cell
  distance_cap_m: 20.0      # d2 on the online grid is capped here
  clearance_margin_m: 0.5   # added to half the vehicle width for a valid cell
  odometry_drift: 0.0       # > 0: align scans with a drifting pose (m per m driven)
  snapshot_every: 2         # cycles between frames of drive.gif
  prior_every: 5            # mu4 > 0: cycles between sweeps of the visibility prior over the whole map
  prior_cell_m: 2.0         # the prior's coarse cells online (a sweep ~ one cycle's time)
  prior_candidates: 48      # hypothetical observers of the online prior (exposure.prior_candidates offline)

name: ""
