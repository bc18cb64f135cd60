base: export
write: {file: odometer.csv, text: "t_s,speed_mps,std_mps,true_speed_mps\n0.02,nan,0.02,0\n"}
