base: export
delete: gnss.csv
