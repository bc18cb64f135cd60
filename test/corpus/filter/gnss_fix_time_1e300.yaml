# a fix 1e300 s after the start (a numpy overflow warning before: no bound on the time)
base: export
write: {file: gnss.csv, text: "t_s,lat_deg,lon_deg,h_m,vn_mps,ve_mps,vd_mps,std_n_m,std_e_m,std_d_m,std_vn_mps,std_ve_mps,std_vd_mps,status,fix_state\n0.2,30.5,114.3,20.1,0.4,1.0,0.4,0.3,0.3,0.3,0.5,0.5,0.5,1,2\n1e300,30.5,114.3,20.2,0.7,-0.4,0.3,0.3,0.3,0.3,0.5,0.5,0.5,1,2\n"}
