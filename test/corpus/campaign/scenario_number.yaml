scenario: 7
