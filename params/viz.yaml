# viz: Foxglove WebSocket bridge. Forwards every topic of the graph (raw CDR, ros2msg
# schemas) and publishes /viz/markers. Every key has a built-in default, so the node runs
# without this file. In Foxglove: Open connection → Foxglove WebSocket → ws://127.0.0.1:8765,
# then Layout → Import from file → params/viz_layout.json.
# Read at start only: every key is read-only while running (a ros2 param set is refused).
viz:
  ros__parameters:
    # TCP port of the WebSocket server, 0…65535 (0 = any free port, printed at start). A
    # port already in use stops the node at start. Read at start only.
    port: 8765
    # Address the server binds to. 127.0.0.1 serves this machine only; 0.0.0.0 serves every
    # interface (anyone who can reach the port sees every topic). Not an address: the node
    # stops at start. Read at start only.
    address: "127.0.0.1"
    # How often the DDS graph is searched for new and gone topics [s], > 0. Larger: a new
    # topic shows later in Foxglove; much smaller costs CPU.
    discovery_period: 0.5
    # How often /viz/markers (sonar cones, path, policy arrows) is published [s], > 0.
    markers_period: 0.2
    # Most samples per second (wall clock) forwarded to the clients per topic [Hz], >= 0;
    # 0 = every sample. At real_time_factor 1 no topic of the node set is faster than 100 Hz,
    # so all pass; a run at real_time_factor 0 (thousands of samples per second) is thinned
    # evenly instead of slowing the loop down. Latched topics (/map, /tf_static) always pass.
    max_rate_hz: 100.0
    # Policy file whose greedy action per cell is drawn as arrows (tasks 1 and 3 towards the
    # current /goal_pose, task 2 everywhere); "" = no arrows. A missing or broken file stops
    # the node at start.
    policy_file: ""
    # Frame of the policy arrows: the arena's frame. Wrong: the arrows float off the map.
    map_frame_id: map
