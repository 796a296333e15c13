"""bt_grasp.drivers.sim"""
