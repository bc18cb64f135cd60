/**:
  ros__parameters:
    frequency: [{a: 1}]
