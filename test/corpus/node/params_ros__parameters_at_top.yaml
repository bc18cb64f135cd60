ros__parameters:
  seed: 3
