base: bag
metadata_custom: {inssim_ros.map_origin: 'north of here'}
