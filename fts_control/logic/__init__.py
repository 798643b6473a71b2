"""What the nodes decide, without ROS: time, staleness, lockstep joins, goals and their sampling."""
