"""The tracker service: the pointer's tip pose from every mocap frame."""
