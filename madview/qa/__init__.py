"""Quality assurance: checks, snapshots, image comparison and the pytest plugin."""
