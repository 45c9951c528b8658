"""Robot kinematics (Pinocchio): TCP frames, FK, IK, joint limits."""
