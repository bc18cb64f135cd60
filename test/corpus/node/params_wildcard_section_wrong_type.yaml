/**:
  ros__parameters:
    seed: abc
