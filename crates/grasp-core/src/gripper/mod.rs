//! The Robotiq 3-Finger Adaptive Gripper: its control interface and finger state machine.
