initial: {lat_deg: [30.5
