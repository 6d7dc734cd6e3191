"""Monte-Carlo campaigns and gain tuning on the batch closed loop, run by Dask (no rclpy)."""
