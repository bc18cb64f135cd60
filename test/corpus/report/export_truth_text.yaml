base: export
write: {file: truth.csv, text: "t_s,lat_deg,lon_deg,h_m,vn_mps,ve_mps,vd_mps,roll_deg,pitch_deg,yaw_deg\n0,zero,114,20,0,0,0,0,0,0\n"}
