"""Flight logs: ROS 2 bags in and out (rosbags), the vehicle's own camera and vehicle file."""
