"""rosbag2 reading, writing and the offline evaluator (the only subpackage importing rosbags)."""
