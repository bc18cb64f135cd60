scenario: nowhere.yaml
