base: export
write: {file: imu.csv, text: "t_s,dtheta_x_rad,dtheta_y_rad,dtheta_z_rad,dvel_x_mps,dvel_y_mps,dvel_z_mps\n0.02,100,0,0,0,0,-0.196\n"}
