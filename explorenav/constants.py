"""Paper constants (Chen, Gupta & Gupta, ICLR 2019; sources in docs/reference.md).

Every number the simulator, the map and the reward share lives here, so that
a change of protocol is one edit.
"""

import math

# Sensors (paper §4.1).
CAMERA_HEIGHT_M = 1.0
CAMERA_FOV_DEG = 60.0
DEPTH_CLIP_M = 3.0
DEFAULT_IMAGE_SIZE = 80

# Agent body: a cylinder; 0.15 m is a LoCoBot-sized base (Habitat uses 0.1).
AGENT_RADIUS_M = 0.15

# Motion primitives (EmbodiedQA / House3D action space).
STEP_M = 0.25
TURN_RAD = math.radians(9.0)

# Allocentric occupancy grid (App. C.3).
MAP_RES_M = 0.05
OBSTACLE_MIN_HEIGHT_M = 0.2
OBSTACLE_MAX_HEIGHT_M = 1.8

# Egocentric policy inputs (App. C.3): 40 m at 0.5 m/px and 4 m at 0.05 m/px.
CROP_SIZE_PX = 80
COARSE_EXTENT_M = 40.0
FINE_EXTENT_M = 4.0

# Reward (App. C.3): alpha per newly covered cell, beta per bump.
REWARD_ALPHA_PER_CELL = 0.0005
REWARD_BETA_BUMP = 0.006

# Episode lengths.
TRAIN_EPISODE_STEPS = 500
DOWNSTREAM_EXPLORE_STEPS = 1500

# The paper's test-time odometry noise levels (Fig. 4): eta = 0 to 10%.
NOISE_SWEEP_ETAS = (0.0, 0.02, 0.04, 0.06, 0.08, 0.10)
