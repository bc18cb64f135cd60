base: gins
delete: gnss.txt
