# camrig rig config for the control computer (the master Pi): read by `camrig trigger`, `camrig arm`,
# `camrig status` and `camrig verify --rig`. Pass it with --rig FILE or set CAMRIG_RIG; the default is
# /etc/camrig/rig.yaml. Unknown keys are errors, so a typo never silently becomes a default.
#
# This example is a 4-camera rig: four camera Pis in a 2x2 arrangement behind one observation window,
# wired to the trigger junction box (paper, Figure 3), each running camrig-node.

name: slope-rig

# One entry per camera node. camera_id is the folder its frames appear in inside a session and must
# match the node's own config (config/node-camN.yaml: camera_id); control is its HTTP control API
# (node config control.listen, default port 8470).
nodes:
  - {name: node0, camera_id: cam0, control: "http://10.0.0.10:8470"}  # top left
  - {name: node1, camera_id: cam1, control: "http://10.0.0.11:8470"}  # top right
  - {name: node2, camera_id: cam2, control: "http://10.0.0.12:8470"}  # bottom left
  - {name: node3, camera_id: cam3, control: "http://10.0.0.13:8470"}  # bottom right

# The master's output line that drives the solid-state relay.
#   backend: gpiod  - a real GPIO line: chip by path, name or label (empty = search all chips),
#                     line by name (GPIO17) or offset ("17")
#   backend: fake   - the fake junction box shared with camrig-node processes on this machine
#                     (bus_path), as `camrig demo` uses
output:
  backend: gpiod
  chip: ""
  line: GPIO17
  active_low: false

# The share as mounted on this computer (the nodes mount the same share; see their storage.path).
storage:
  path: /mnt/camrig

# Defaults for `camrig trigger` (overridden by --count, --rate, --width-ms).
trigger:
  width_ms: 20      # relay pulse; longer than the contact bounce the nodes lock out (trigger.lockout_ms)
  rate_hz: 1.0      # paper, APT test: 1 frame per second
  count: 1
  realtime: true    # try SCHED_FIFO + mlockall; reported, not required, when not permitted

# What `camrig verify --rig` accepts.
verify:
  # edge CLOCK_REALTIME spread across nodes for one trigger: chrony offset + interrupt latency
  max_edge_spread_us: 2000
  # frame CLOCK_REALTIME spread: free-running sensors are not phase-locked, so about one frame
  # duration (100 ms at 10 fps) plus margin
  max_sensor_spread_us: 110000
  # |frame - edge| for every frame
  max_edge_to_frame_ms: 150

# camrig-master, the service on the master Pi (docs/control-api.md "Master service"): it holds the
# output line above and fires it on request; `camrig fire` and the rig page (http://MASTER:8471/)
# reach it at control. Without this section `camrig fire` refuses and `camrig trigger` on the master
# drives the line itself.
master:
  control: "http://10.0.0.1:8471"
  listen: "0.0.0.0:8471"

http:
  timeout_ms: 1500  # per request to a node; nodes are queried in parallel
