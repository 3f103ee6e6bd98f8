"""``hydra/launcher=ray``: a Hydra sweep's jobs as Ray tasks, on a local Ray instance or a
Ray cluster (shipped with tendon_rl; see :mod:`.ray_launcher`)."""
