"""Phase-plane planning on the reduced dynamics arrays only (knows nothing of robots or ROS)."""
