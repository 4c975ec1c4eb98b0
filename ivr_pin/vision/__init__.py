"""Vision: camera images to blobs, 3-D points, joint angles and targets. Never imports mujoco."""
