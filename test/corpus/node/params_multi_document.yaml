inssim_node:
  ros__parameters:
    seed: 3
---
inssim_node:
  ros__parameters:
    loop: true
