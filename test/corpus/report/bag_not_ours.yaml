base: bag
write: {file: metadata.yaml, text: 'rosbag2_bagfile_information: {version: 9}'}
