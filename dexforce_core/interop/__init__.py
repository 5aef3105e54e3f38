"""Formats of other tools, one module per format, speaking only in recordings and arrays
(never the server).

Data out: `export` (the entry point), `lerobot` (LeRobot v3.0), `dp_zarr` (Diffusion
Policy's ReplayBuffer zarr), `gltf` (3D models for Foxglove); the `export` extra.
ROS 2: `ros2_map` (how a bag maps onto the studio's hand; the `wonik_ros2` and
`simlab_v4` presets), `ros2_import` (a ROS 2 MCAP or rosbag2 folder -> a recording) and
`ros2_targets` (a recording's x_f -> ROS 2 PointStamped MCAP or CSV for the real robot);
the `ros2` extra. The optional libraries are imported only when a format is used.
"""

from dexforce_core.interop.ros2_map import PRESETS, Ros2Map, load_map

__all__ = ["PRESETS", "Ros2Map", "load_map"]
