"""The learned policies: configurations, models, processors, checkpoints, training."""
