base: export
write: {file: gnss_heading.csv, text: "t_s,heading_deg,pitch_deg,std_heading_deg,std_pitch_deg\n0.2,10,100,0.2,0.2\n"}
