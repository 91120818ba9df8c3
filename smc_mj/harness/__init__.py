"""The loop core: the closed loop (reference and compiled paths, batches), the disturbance channels and the metrics.
May import control/, plants/ and the top-level helpers; never scenario/, studies/, outputs/ or cli/."""
