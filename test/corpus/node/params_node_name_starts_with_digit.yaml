9node:
  ros__parameters:
    seed: 3
