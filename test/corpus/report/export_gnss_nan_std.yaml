# NaN is 'no fix' only in a fix's position and velocity, not in its 1-sigma
base: export
append: {file: gnss.csv, text: "30.2,30.5,114.3,20,0,0,0,nan,0.3,0.3,0.5,0.5,0.5,1,2\n"}
