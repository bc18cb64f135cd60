base: export
write: {file: gnss_heading.csv, text: "t_s,heading_deg,pitch_deg,std_heading_deg,std_pitch_deg\n0.205,10,0,0.3,0.3\n"}
