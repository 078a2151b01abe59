"""Messages <-> model without ROS: topic config, input tracker, message builders, soil map, the loop core."""
