inssim_node:
  ros__parameters:
    scenario: /nonexistent/scenario.yaml
