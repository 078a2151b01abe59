"""
Messages <-> model without ROS.

Topic config, input tracker, message builders, soil map and the loop core.
"""
