"""bt_grasp.drivers.real"""
