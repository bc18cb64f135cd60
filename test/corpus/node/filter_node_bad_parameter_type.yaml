# unused: the case is in its ros_args
