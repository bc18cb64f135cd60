# run.yaml's duration beyond a year (an OverflowError before: 1e308 s times the rate is inf)
base: export
update_yaml: {file: run.yaml, set: {duration_s: 1.0e+308}}
