"""The calibrator service: the robot user frame in mocap coordinates, by the cuboid-edge method."""
