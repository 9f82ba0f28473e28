"""Ground tools: one CLI (`uav-gcs`) to start the stack, fly missions, and analyse flights."""
