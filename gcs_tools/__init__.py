"""Ground tools users run against a vehicle: the `uav-gcs` CLI, the client, commands, logs, fly, mission files."""
