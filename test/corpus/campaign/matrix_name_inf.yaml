scenario: drive.yaml
matrix: {name: [.inf]}   # a key the scenario takes as text: still no key for it
