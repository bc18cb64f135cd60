base: bag
write: {file: metadata.yaml, text: 'rosbag2_bagfile_information: {custom_data: {inssim_ros.run: "[x", inssim_ros.map_origin: "1 2 3"}}'}
